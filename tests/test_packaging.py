"""The wheel holds every module of the layer folders, and an installed wheel imports.

The folders at the top (models/ sessions/ web/ server/) become ``exogait.<folder>`` through
pyproject.toml's package-dir mapping, which lists every package by hand: a package left out
of that list would be missing from the wheel (and the Docker image) while the editable
install, which maps whole folders, still finds it.
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("models", "sessions", "web", "server")

pytestmark = pytest.mark.slow


def _source_files() -> set[str]:
    """Every file of the layer folders that the package needs, as its path in the wheel."""
    found = set()
    for layer in LAYERS:
        for path in (ROOT / layer).rglob("*"):
            if (
                path.is_file()
                and "__pycache__" not in path.parts
                and path.suffix in {".py", ".mako"}
            ):
                found.add(f"exogait/{path.relative_to(ROOT).as_posix()}")
    return found


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(out), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert build.returncode == 0, build.stderr
    (built,) = out.glob("exogait-*.whl")
    return built


def test_the_wheel_holds_every_module_of_the_layer_folders(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
    expected = _source_files()
    assert len(expected) > 50  # the folders were found at all
    missing = sorted(expected - names)
    assert not missing, f"not in the wheel (list their packages in pyproject.toml): {missing}"
    assert not any(name.startswith(LAYERS) for name in names), "a layer outside exogait/"


def test_an_installed_wheel_imports_the_layers_from_itself(wheel: Path, tmp_path: Path) -> None:
    target = tmp_path / "site"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(target),
         str(wheel)],
        capture_output=True,
        text=True,
        timeout=300,
    )  # fmt: skip
    assert install.returncode == 0, install.stderr
    # The test venv's editable install maps the same names to the working tree; the wheel's
    # copy comes first on sys.path, and each module must be found there.
    probe = (
        "import sys; sys.path.insert(0, sys.argv[1])\n"
        "import exogait.models.dmp as a, exogait.sessions.stamp as b, exogait.web.live as c\n"
        "import exogait.server.app as d\n"
        "from exogait.sessions.schema import head_revision\n"
        "mods = [a, b, c, d]\n"
        "assert all(m.__file__.startswith(sys.argv[1]) for m in mods), [m.__file__ for m in mods]\n"
        "print(head_revision())\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", probe, str(target)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,  # not the repository's root, whose folders would shadow nothing
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip(), "the wheel's migrations name no revision"
