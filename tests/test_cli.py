"""The ``exogait`` console script, run as a real subprocess."""

import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from exogait.server.bench.learning import free_port
from exogait.sessions.stamp import science_stamp

EXOGAIT = str(Path(sys.executable).with_name("exogait"))


def run(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """The console script; ``env`` adds to (does not replace) this process's environment."""
    return subprocess.run(
        [EXOGAIT, *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=None if env is None else {**os.environ, **env},
    )


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (("episode", "--bogus"), "No such option: --bogus"),
        (("episode", "--k", "abc"), "'--k'"),
        (("episode", "--k"), "Option '--k' requires an argument"),
        (("goal",), "Missing option '--k'"),
        (("users", "add"), "Missing argument"),
    ],
)
def test_usage_errors_are_one_line_too(args: tuple[str, ...], says: str) -> None:
    out = run(*args)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.startswith("error: ") and says in out.stderr, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_help_lists_commands() -> None:
    out = run("--help")
    assert out.returncode == 0
    assert "goal" in out.stdout


@pytest.mark.parametrize("group", [[], ["bench"], ["users"], ["db"]])
def test_help_lists_each_command_with_a_whole_sentence(group: list[str]) -> None:
    out = run(*group, "--help")
    lines = out.stdout.split("Commands:\n")[1].strip().splitlines()
    assert len(lines) >= 2
    for line in lines:
        command, summary = line.split(maxsplit=1)
        # Click cuts a summary at its first full stop ("Fig. 6") or past ~60 characters ("...").
        assert summary.endswith(".") and not summary.endswith("..."), line


def test_weights_default_reads_as_a_third_each() -> None:
    for command in ("episode", "learn"):
        text = " ".join(run(command, "--help").stdout.split())
        assert "[default: (1/3 each)]" in text and "0.333" not in text


def test_goal_json() -> None:
    out = run("goal", "--k", "1.53", "--t", "0.13", "--z-com", "0.9", "--slope", "12", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["g_m"] == pytest.approx(0.147)
    assert data["h_m"] == pytest.approx(0.147 * 0.21256, rel=1e-3)


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--k", "nan", "--t", "0.1", "--z-com", "0.9"], "--k"),
        (["--k", "1", "--t", "0.1", "--z-com", "0.9", "--slope", "30"], "--slope"),
        (["--k", "1", "--t", "0.1", "--z-com", "-1"], "--z-com"),
        (["--k", "1.53", "--t", "0.13", "--z-com", "90"], "--z-com"),  # centimetres
        (["--k", "1.53", "--t", "0.13", "--z-com", "0.1"], "--z-com"),
        (["--k", "1e308", "--t", "1e308", "--z-com", "1e-300"], "--k"),  # g overflowed
        (["--k", "1.5", "--t", "0.6", "--z-com", "0.9"], "--t"),
    ],
)
def test_goal_bad_input_is_one_line_exit_2(args: list[str], option: str) -> None:
    out = run("goal", *args)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert out.stderr.startswith(f"error: {option}"), out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_episode_table_and_json() -> None:
    out = run("episode", "--slope", "6", "--steps", "2")
    assert out.returncode == 0, out.stderr
    assert "stable steps m = 2/2" in out.stdout
    out = run("episode", "--slope", "6", "--steps", "2", "--json", "--fixed-step", "0.12")
    data = json.loads(out.stdout)
    assert data["m"] == 2 and data["steps"][0]["g_m"] == pytest.approx(0.12)
    assert data["stamp"] == science_stamp()


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--slope", "25"], "--slope"),
        (["--slope", "-1"], "--slope"),
        (["--k", "nan"], "--k"),
        (["--t", "inf"], "--t"),
        (["--steps", "0"], "--steps"),
        (["--patient-mass", "400"], "--patient-mass"),
        (["--patient-height", "0.5"], "--patient-height"),
        (["--weights", "1,1"], "--weights"),
        (["--weights", "-1,1,1"], "--weights"),
        (["--weights", "101,1,1"], "--weights"),
        # The API's bounds (server/schemas.py), from models/limits.py and pi2.py:
        (["--steps", "100000"], "--steps"),
        (["--steps", "13"], "--steps"),
        (["--fixed-step", "5"], "--fixed-step"),
        (["--fixed-step", "0"], "--fixed-step"),
        (["--fixed-step", "-0.1"], "--fixed-step"),
        (["--k", "9"], "--k"),
        (["--k", "0.4"], "--k"),
        (["--t", "0.6"], "--t"),
        (["--crutch-jitter", "1000"], "--crutch-jitter"),
        (["--crutch-jitter", "0.001", "--seed", "-1"], "--seed"),
        (["--crutch-jitter", "0.001", "--seed", str(2**31)], "--seed"),
        # Options that would change nothing:
        (["--with-motion"], "--with-motion"),
        (["--fixed-step", "0.12", "--k", "1.53"], "--k"),
        (["--fixed-step", "0.12", "--t", "0.13"], "--t"),
        (["--seed", "3"], "--seed"),
        (["--seed", "3", "--crutch-jitter", "0"], "--seed"),
        (["--runs", "3"], "--runs"),
        (["--runs", "1"], "--runs"),  # given, it would change nothing either
        (["--runs", "0", "--crutch-jitter", "0.002"], "--runs"),
        (["--runs", "101", "--crutch-jitter", "0.002"], "--runs"),
        (["--workers", "1"], "--workers"),
        (["--runs", "2", "--crutch-jitter", "0.002", "--workers", "0"], "--workers"),
        (["--runs", "2", "--crutch-jitter", "0.002", "--json", "--with-motion"], "--with-motion"),
        (["--runs", "2", "--crutch-jitter", "0.002", "--seed", str(2**31 - 1)], "--seed"),
    ],
)
def test_episode_bad_input_is_one_line_exit_2(args: list[str], option: str) -> None:
    out = run("episode", *args)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert out.stderr.startswith(f"error: {option}")
    assert len(out.stderr.strip().splitlines()) == 1


def test_model_writes_mjcf_that_mujoco_loads(tmp_path: Path) -> None:
    import mujoco

    xml = tmp_path / "heha.xml"
    out = run(
        "model",
        "--patient-mass",
        "75",
        "--patient-height",
        "1.75",
        "--slope",
        "12",
        "--xml",
        str(xml),
    )
    assert out.returncode == 0, out.stderr
    assert mujoco.MjModel.from_xml_path(str(xml)).nu == 8
    out = run("model", "--slope", "40", "--xml", str(xml))
    assert out.returncode == 2 and "--slope" in out.stderr
    out = run("model", "--xml", str(tmp_path))
    assert out.returncode == 2 and "directory" in out.stderr


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--rollouts", "1"], "--rollouts"),
        (["--lambda", "0"], "--lambda"),
        (["--sigma", "-0.1,0.1"], "--sigma"),
        (["--sigma", "0.1"], "--sigma"),
        (["--updates", "0"], "--updates"),
        (["--k0", "9"], "--k0"),
        (["--t0", "0.9"], "--t0"),
        (["--workers", "0"], "--workers"),
        (["--workers", "1000"], "--workers"),
        # The API's bounds (server/schemas.py), from models/limits.py:
        (["--updates", "51"], "--updates"),
        (["--rollouts", "11"], "--rollouts"),
        (["--steps", "13"], "--steps"),
        (["--lambda", "11"], "--lambda"),
        (["--seed", str(2**31)], "--seed"),
        (["--seed", "-1"], "--seed"),
        (["--sigma", "1e9,1e9"], "--sigma"),
        (["--sigma", "nan,0.1"], "--sigma"),
        (["--sigma", "0,0"], "--sigma"),  # no exploration: nothing to learn from
        (["--weights", "0,0,0"], "--weights"),
    ],
)
def test_learn_bad_input_is_one_line_exit_2(args: list[str], option: str) -> None:
    base = {"--k0": "2", "--t0": "0.1"}
    for a, b in zip(args[::2], args[1::2], strict=True):
        base[a] = b
    out = run("learn", *[x for kv in base.items() for x in kv])
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    assert out.stderr.startswith(f"error: {option}"), out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_an_output_is_replaced_whole_or_left_as_it_was(tmp_path: Path) -> None:
    from exogait.server.outputs import replacing

    path = tmp_path / "history.csv"
    path.write_text("precious\n")
    with pytest.raises(OSError), replacing(path) as f:  # a full disk, say, halfway
        f.write("half a ")
        raise OSError(28, "No space left on device")
    assert path.read_text() == "precious\n" and [p.name for p in tmp_path.iterdir()] == [path.name]
    with replacing(path) as f:
        f.write("new\n")
    assert path.read_text() == "new\n" and len(list(tmp_path.iterdir())) == 1
    link = tmp_path / "link.csv"  # a link is written through, not replaced by a file
    link.symlink_to(path)
    with replacing(link) as f:
        f.write("through\n")
    assert link.is_symlink() and path.read_text() == "through\n"


def test_an_interrupted_learn_says_how_far_it_got_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "history.csv"
    out.write_text("earlier history\n")
    proc = subprocess.Popen(
        [EXOGAIT, "learn", "--k0", "2", "--t0", "0.1", "--updates", "30", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    assert proc.stderr is not None
    assert proc.stderr.readline().startswith("update  0:")  # the job runs
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C at a terminal: the workers get it too
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert re.search(
        r"interrupted: after \d+ evaluated update\(s\), no result; .* not written", err
    )
    assert out.read_text() == "earlier history\n" and len(list(tmp_path.iterdir())) == 1


def test_learn_small_job_json_and_csv(tmp_path: Path) -> None:
    csv_path = tmp_path / "history.csv"
    out = run(
        "learn",
        "--k0",
        "2",
        "--t0",
        "0.1",
        "--slope",
        "6",
        "--steps",
        "2",
        "--rollouts",
        "2",
        "--updates",
        "1",
        "--workers",
        "1",
        "--json",
        "--out",
        str(csv_path),
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert len(data["history"]) == 2 and data["stop_reason"] in {"update limit", "converged"}
    best = min(data["history"], key=lambda u: u["evaluation"]["cost"])
    assert data["theta"] == best["theta"] and data["result_update"] == best["index"]
    assert data["stamp"] == science_stamp()
    lines = csv_path.read_text().strip().splitlines()
    assert lines[0].startswith("update,k,t,cost") and len(lines) == 3


def test_reproduce_bad_input(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    for args, option in (
        (["--out", str(afile)], "--out"),
        (["--out", str(afile / "sub")], "--out"),
        (["--out", str(tmp_path / "r"), "--workers", "0"], "--workers"),
    ):
        out = run("reproduce", "--quick", *args)
        assert out.returncode == 2, out.stderr
        assert out.stderr.startswith(f"error: {option}"), out.stderr
        assert len(out.stderr.strip().splitlines()) == 1


def strict_json(text: str) -> object:
    """JSON as the standard has it: NaN and Infinity (which json.dumps writes) are errors."""

    def reject(constant: str) -> None:
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=reject)


@pytest.mark.parametrize("command", ["episode", "learn"])
def test_weights_are_capped_as_the_api_caps_them(command: str) -> None:
    from exogait.models.limits import MAX_WEIGHT

    args = ["--k0", "2", "--t0", "0.1"] if command == "learn" else ["--steps", "1"]
    out = run(command, *args, "--weights", "1e308,1e308,1e308", "--json")
    assert out.returncode == 2, out.stdout
    assert out.stderr.startswith("error: --weights"), out.stderr
    assert f"{MAX_WEIGHT:g}" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    out = run("episode", "--steps", "1", "--weights", f"{MAX_WEIGHT:g},0,{MAX_WEIGHT:g}", "--json")
    assert out.returncode == 0, out.stderr
    assert strict_json(out.stdout)["m"] in (0, 1)


def test_json_output_never_holds_nan_or_infinity() -> None:
    from exogait.server.cli.common import json_text

    text = json_text({"a": math.nan, "b": [1.0, -math.inf, {"c": math.inf}], "d": 2.5})
    assert strict_json(text) == {"a": None, "b": [1.0, None, {"c": None}], "d": 2.5}
    # A real episode that falls in its first step has no stable step to average over.
    out = run("episode", "--k", "1.23", "--t", "-0.2", "--steps", "2", "--json")
    assert out.returncode == 0, out.stderr
    data = strict_json(out.stdout)
    assert data["m"] == 0 and data["mean_crutch_load_n"] is None


def test_learn_checks_out_before_the_job(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    job = ["--k0", "2", "--t0", "0.1", "--steps", "1", "--rollouts", "2", "--updates", "1"]
    for bad, named in (
        (Path("/nonexistent/dir/h.csv"), "/nonexistent/dir"),
        (afile / "h.csv", str(afile)),
        (tmp_path, str(tmp_path)),
    ):
        out = run("learn", *job, "--workers", "1", "--out", str(bad))
        assert out.returncode == 2
        # One line and nothing else: no "update 0: ..." progress, so the job never started.
        assert out.stderr.startswith("error: --out: cannot write"), out.stderr
        assert named in out.stderr and len(out.stderr.strip().splitlines()) == 1
        assert out.stdout == ""
    out = run("model", "--xml", "/nonexistent/dir/heha.xml")
    assert out.returncode == 2 and out.stderr.startswith("error: --xml: cannot write /nonexistent")


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_reproduce_checks_every_output_before_any_work(tmp_path: Path) -> None:
    (tmp_path / "report.md").mkdir()  # the report, written last, could not be
    missing = tmp_path / "no" / "such"  # a mistyped path: nothing is made
    cases = (("/proc", "/proc"), (str(tmp_path), "report.md"), (str(missing), str(missing.parent)))
    for out_dir, named in cases:
        out = run("reproduce", "--quick", "--workers", "1", "--out", out_dir)
        assert out.returncode == 2, out.stderr
        assert out.stderr.startswith("error: --out "), out.stderr
        assert named in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["report.md"]  # no probe file left behind


def test_episode_options_that_change_something_are_taken() -> None:
    out = run("episode", "--steps", "1", "--json", "--with-motion")
    assert out.returncode == 0, out.stderr
    motion = strict_json(out.stdout)["motion"]
    assert len(motion["t"]) == len(motion["qpos"]) > 10
    # The seed changes the jittered crutch placements, hence the episode.
    walks = [
        strict_json(
            run(
                "episode", "--steps", "1", "--json", "--crutch-jitter", "0.01", "--seed", seed
            ).stdout
        )
        for seed in ("1", "2")
    ]
    assert walks[0]["steps"][0]["crutch_load_n"] != walks[1]["steps"][0]["crutch_load_n"]
    out = run("episode", "--steps", "1", "--fixed-step", "0.6", "--json")  # the bound itself
    assert out.returncode == 0, out.stderr


def test_episode_runs_walk_the_gait_once_per_jitter_seed_and_count_the_whole_walks() -> None:
    """``--runs`` is the single episode of each seed, walked on two workers; the count is of
    the runs that walked all N steps. (This learned gait, [1.894, 0.038] on 12 degrees, sits
    at the edge of a fall: with 2 mm of jitter some of these seeds fall, some walk.)"""
    gait = ("--k", "1.894", "--t", "0.038", "--steps", "6", "--crutch-jitter", "0.002")
    out = run("episode", *gait, "--runs", "3", "--seed", "3", "--workers", "2", "--json")
    assert out.returncode == 0, out.stderr
    data = strict_json(out.stdout)
    assert [r["seed"] for r in data["runs"]] == [3, 4, 5] and data["n_runs"] == 3
    assert data["crutch_jitter_m"] == 0.002
    for r in data["runs"]:
        single = strict_json(run("episode", *gait, "--seed", str(r["seed"]), "--json").stdout)
        assert {k: v for k, v in r.items() if k != "seed"} == {
            k: v for k, v in single.items() if k != "stamp"
        }
    walked = sum(r["m"] == 6 for r in data["runs"])
    assert 0 < walked < 3  # some fall, some walk: the count is not all or nothing
    assert data["walked_all_steps"] == walked
    table = run("episode", *gait, "--runs", "3", "--seed", "3")
    assert table.returncode == 0, table.stderr
    lines = table.stdout.strip().splitlines()
    assert [line.split()[:2] for line in lines[1:4]] == [
        [str(r["seed"]), f"{r['m']}/6"] for r in data["runs"]
    ]
    assert lines[-1] == (
        f"walked all 6 steps in {walked} of 3 runs (crutch jitter 0.002 m SD, seeds 3-5)"
    )


def test_users_token_list_and_revoke(tmp_path: Path) -> None:
    from exogait.sessions import open_database, users

    db = ["--db", str(tmp_path / "users.sqlite3")]

    def user(*args: str, code: int = 0) -> list[str]:
        out = run("users", *args, *db)
        assert out.returncode == code, out.stderr
        return out.stdout.strip().splitlines() if code == 0 else [out.stderr.strip()]

    assert user("list") == [
        "no users yet; create one with: exogait users add NAME --role clinician"
    ]
    first = user("add", "alice")[-1]
    user("add", "root", "--role", "admin")
    listing = user("list")
    assert [line.split() for line in listing] == [
        ["id", "name", "role", "token"],  # the id: what the audit log names a user by
        ["1", "alice", "clinician", "active"],
        ["2", "root", "admin", "active"],
    ]
    assert user("revoke", "alice") == ["revoked the token of 'alice'"]
    again = user("revoke", "alice")  # says so, and is no error: the token is revoked
    assert len(again) == 1 and "already revoked" in again[0] and "nothing changed" in again[0]
    listing = user("list")
    assert listing[1].split()[1:4] == ["alice", "clinician", "revoked"] and "active" in listing[2]
    assert first not in "\n".join(listing)  # never a token (nor its hash)

    assert user("add", "alice", code=2)[0].startswith("error: a user named 'alice' already exists")
    reenabled = user("token", "alice")
    assert reenabled[0].startswith("re-enabled clinician 'alice', revoked since ")
    second = reenabled[-1]
    newest = user("token", "alice")
    assert "the old one no longer works" in newest[0]
    assert "active" in user("list")[1]
    with open_database(db[1]) as database:
        assert users.authenticate(database, first) is None
        assert users.authenticate(database, second) is None
        assert users.authenticate(database, newest[-1]).name == "alice"

    for args, message in (
        (["token", "nobody"], "error: no user named 'nobody'"),
        (["revoke", "nobody"], "error: no user named 'nobody'"),
        (["add", "bob", "--role", "superuser"], "error: --role must be one of"),
        (["add", "b b"], "error: NAME must be"),
    ):
        (line,) = user(*args, code=2)
        assert line.startswith(message), line


def test_a_mistyped_database_path_is_an_error_not_a_new_database(tmp_path: Path) -> None:
    missing = tmp_path / "typo" / "x.sqlite3"
    out = run("users", "list", "--db", str(missing))
    assert out.returncode == 2
    assert out.stderr.startswith("error: --db: "), out.stderr
    assert f"directory {missing.parent} " in out.stderr and "does not exist" in out.stderr
    # From the environment, the message names the variable, not an option that was not given.
    out = run("users", "list", env={"EXOGAIT_DATABASE_URL": f"sqlite:///{missing}"})
    assert out.returncode == 2
    assert out.stderr.startswith("error: EXOGAIT_DATABASE_URL: the directory"), out.stderr
    assert not missing.parent.exists()
    # Set but empty (an unset ${VAR} in a compose file) is an error too, not the default.
    out = run("users", "list", env={"HOME": str(tmp_path), "EXOGAIT_DATABASE_URL": " "})
    assert out.returncode == 2
    assert out.stderr.startswith("error: EXOGAIT_DATABASE_URL is set but empty"), out.stderr
    assert not (tmp_path / ".local").exists()
    # The built-in default (the variable unset) is the one path whose directory is created.
    unset = {k: v for k, v in os.environ.items() if k != "EXOGAIT_DATABASE_URL"}
    out = subprocess.run([EXOGAIT, "users", "list"], capture_output=True, text=True,
                         timeout=120, env={**unset, "HOME": str(tmp_path)})  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert (tmp_path / ".local/share/exogait/exogait.sqlite3").is_file()


def test_only_serve_and_db_upgrade_upgrade_a_schema_and_a_newer_one_is_never_touched(
    tmp_path: Path,
) -> None:
    """An admin's `users list` from a newer exogait must not upgrade the database under an
    older server; a database made by a newer exogait is a one-line error, not a traceback."""
    from alembic import command

    from exogait.sessions import db as dbmod

    path = str(tmp_path / "x.sqlite3")
    status = run("db", "status", "--db", path)
    assert status.returncode == 1 and "no schema yet" in status.stdout
    assert not Path(path).exists()  # asking made no database
    assert run("users", "add", "ana", "--db", path).returncode == 0  # an empty one: created
    head = dbmod.HEAD_REVISION
    assert run("db", "status", "--db", path).stdout.splitlines()[-1] == f"schema {head}: up to date"
    old = dbmod.REVISIONS[-2]
    engine = dbmod.make_engine(path)
    with engine.begin() as connection:
        command.downgrade(dbmod.alembic_config(connection), old)
    out = run("users", "list", "--db", path)
    assert out.returncode == 2 and out.stderr == (
        f"error: --db: the database's schema is at revision {old}, older than this exogait's "
        f"{head}: it needs an upgrade (back the database up first); `exogait db upgrade` does "
        "it\n"
    )
    assert dbmod.schema_revision(path) == old  # untouched
    for refused in (  # a server told not to upgrade (images that update themselves)
        run("serve", "--port", str(free_port()), "--no-live", "--no-upgrade", "--db", path),
        run("serve", "--port", str(free_port()), "--no-live", "--db", path,
            env={"EXOGAIT_NO_UPGRADE": "1"}),
    ):  # fmt: skip
        assert refused.returncode == 2, refused.stderr
        assert f"revision {old}, older than this exogait's" in refused.stderr
        assert dbmod.schema_revision(path) == old
    status = run("db", "status", "--db", path)
    assert status.returncode == 1 and f"schema {old}, this exogait's is {head}" in status.stdout
    up = run("db", "upgrade", "--db", path)
    assert up.returncode == 0 and up.stdout == f"schema upgraded from {old} to {head}\n"
    assert run("users", "list", "--db", path).stdout.split()[4:6] == ["1", "ana"]  # kept
    with engine.begin() as connection:
        connection.execute(dbmod.text("UPDATE alembic_version SET version_num = '9999'"))
    engine.dispose()
    for args in (["users", "list"], ["serve", "--port", str(free_port()), "--no-live"],
                 ["db", "upgrade"]):  # fmt: skip
        out = run(*args, "--db", path)
        assert out.returncode == 2 and out.stderr == (
            "error: --db: the database's schema is at revision 9999, which this exogait "
            f"(schema {head}) does not know: it was made by a newer exogait; use that one\n"
        ), (args, out.stderr)
    assert run("db", "status", "--db", path).returncode == 3  # (2 is an error's)


@pytest.mark.parametrize(
    ("url", "says"),
    [
        ("postgresql://postgres@127.0.0.1:5432", "name the database in the URL"),
        ("postgresql://postgres@127.0.0.1:5432/", "name the database in the URL"),
        ("postgresql://postgres@127.0.0.1:notaport/x", "URL: its port is not a number"),
        ("postgresql://postgres@127.0.0.1:0/x", "the port must be in 1-65535, got 0"),
        ("postgresql://postgres@[::1/x", "is not a valid database URL"),
    ],
)
def test_a_bad_postgresql_url_is_a_one_line_error(url: str, says: str) -> None:
    """Without a database name psycopg would quietly use the user's own (``postgres``)."""
    out = run("users", "list", "--db", url)
    assert out.returncode == 2 and out.stderr.startswith("error: --db: database url"), out.stderr
    assert says in out.stderr and len(out.stderr.splitlines()) == 1


def test_a_file_that_is_no_database_is_a_one_line_error(tmp_path: Path) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_text("not a database")
    for args in (["users", "list"], ["serve", "--port", str(free_port()), "--no-live"]):
        out = run(*args, "--db", str(notes))
        assert out.returncode == 2, out.stderr
        assert out.stderr == "error: --db: cannot open the database: file is not a database\n"


def test_serve_refuses_options_it_could_not_honour(tmp_path: Path) -> None:
    """Each is a one-line error naming the option, before the database is touched: never a
    traceback, never an option quietly ignored or replaced."""
    db, port = str(tmp_path / "x.sqlite3"), free_port()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = taken.getsockname()[1]
        for args, message in (
            (["--live-port", str(port)], f"--live-port: {port} is --port already"),
            (["--live-port", str(busy)], f"--live-port: cannot listen on 127.0.0.1:{busy}"),
            (["--no-live", "--live-port", str(free_port())], "--live-port: there is no live"),
            (["--workers", "99"], "--workers must be in [1, "),
            (["--forwarded-allow-ips", "proxy.local"], "--forwarded-allow-ips: 'proxy.local' is"),
            (["--forwarded-allow-ips", " , "], "--forwarded-allow-ips: give at least one"),
        ):
            out = run("serve", "--port", str(port), "--db", db, *args)
            assert out.returncode == 2, (args, out.stderr)
            assert out.stderr.startswith(f"error: {message}"), (args, out.stderr)
            assert len(out.stderr.splitlines()) == 1
    # The same options from the environment (a container's -e): the error names the variable.
    for env, message in (
        ({"EXOGAIT_WORKERS": "99"}, "EXOGAIT_WORKERS must be in [1, "),
        ({"EXOGAIT_QUEUE_SIZE": "0"}, "EXOGAIT_QUEUE_SIZE must be >= 1, got 0"),
        ({"EXOGAIT_FORWARDED_ALLOW_IPS": "proxy.local"}, "EXOGAIT_FORWARDED_ALLOW_IPS: 'proxy"),
        ({"EXOGAIT_WORKERS": ""}, "EXOGAIT_WORKERS is set but empty"),  # never the default
        ({"EXOGAIT_WORKERS": "two"}, "Invalid value for '--workers' (env var: 'EXOGAIT_WORK"),
    ):
        out = run("serve", "--port", str(port), "--db", db, env=env)
        assert out.returncode == 2, (env, out.stderr)
        assert out.stderr.startswith(f"error: {message}"), (env, out.stderr)
        assert len(out.stderr.splitlines()) == 1
    assert not Path(db).exists()


def test_bench_episode_prints_its_figures_and_the_physics_ceiling() -> None:
    out = run("bench", "episode", "--steps", "1", "--repeats", "1")
    assert out.returncode == 0, out.stderr
    ratio = re.search(r"runner / raw: ([0-9.]+)", out.stdout)
    ceiling = re.search(r"raw mj_step alone: ([0-9]+)x real time", out.stdout)
    assert ratio and ceiling, out.stdout
    assert float(ratio.group(1)) > 0 and int(ceiling.group(1)) > 0
