"""The layer contract of ``make lint``: models <- sessions <- web <- server, and a pure models.

The contracts live in pyproject.toml (import-linter). These tests run them on the real tree
and on a small tree of the same package names with one forbidden import in it, to show that
the contract catches what it is meant to catch; and they check that ruff refuses a bare
``import models``, which would load the folder a second time, outside ``exogait``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
LAYERS = ("models", "sessions", "web", "server")


def _contracts_toml() -> str:
    """The repository's import-linter settings, as a pyproject.toml of their own."""
    settings = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]

    def value(v: object) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return '"' + str(v) + '"'

    lines = ["[tool.importlinter]"]
    lines += [f"{k} = {value(v)}" for k, v in settings.items() if k != "contracts"]
    for contract in settings["contracts"]:
        lines.append("[[tool.importlinter.contracts]]")
        lines += [f"{k} = {value(v)}" for k, v in contract.items()]
    return "\n".join(lines) + "\n"


def _lint_imports(cwd: Path, pythonpath: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    (cwd / "contracts.toml").write_text(_contracts_toml())
    return subprocess.run(
        [str(BIN / "lint-imports"), "--config", "contracts.toml", "--no-cache"],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def _tree(root: Path, models_imports: str) -> Path:
    """A tree of the four layers under the namespace ``exogait``, models importing
    ``models_imports`` and every other layer importing only the one below it."""
    below = {"models": None, "sessions": "models", "web": "sessions", "server": "web"}
    for layer, lower in below.items():
        folder = root / "exogait" / layer
        folder.mkdir(parents=True)
        body = models_imports if layer == "models" else f"import exogait.{lower}\n"
        (folder / "__init__.py").write_text(body)
        (folder / "part.py").write_text('"""A module."""\n')
    return root


def test_the_repository_keeps_its_layer_contracts(tmp_path: Path) -> None:
    run = _lint_imports(tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "0 broken" in run.stdout


def test_a_tree_that_keeps_the_layers_passes(tmp_path: Path) -> None:
    tree = _tree(tmp_path / "src", "import numpy\n")
    run = _lint_imports(tmp_path, tree)
    assert run.returncode == 0, run.stdout + run.stderr


@pytest.mark.parametrize(
    ("models_imports", "broken"),
    [
        ("import exogait.server.part\n", "Layers"),
        ("from exogait.sessions import part\n", "Layers"),
        ("import threading\n", "models is pure"),
        ("import sqlalchemy\n", "models is pure"),
    ],
)
def test_an_upward_or_impure_import_breaks_the_contract(
    tmp_path: Path, models_imports: str, broken: str
) -> None:
    tree = _tree(tmp_path / "src", models_imports)
    run = _lint_imports(tmp_path, tree)
    assert run.returncode == 1, run.stdout + run.stderr
    assert broken in run.stdout and "BROKEN" in run.stdout, run.stdout


@pytest.mark.parametrize("layer", LAYERS)
def test_ruff_refuses_importing_a_folder_by_its_bare_name(tmp_path: Path, layer: str) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text(f"import {layer}.x\n\nprint({layer})\n")
    run = subprocess.run(
        [str(BIN / "ruff"), "check", "--config", str(ROOT / "pyproject.toml"), "--select",
         "TID251", "--no-cache", str(probe)],
        capture_output=True,
        text=True,
        timeout=60,
    )  # fmt: skip
    assert run.returncode == 1, run.stdout
    assert f"import exogait.{layer}, not the folder" in run.stdout
