"""The command line as a user meets it (issue 12): every mistake is one line on stderr with
a documented exit code (README "Exit codes"), run in a subprocess like a shell would."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tools.synthetic_run import write_synthetic_run

ROOT = Path(__file__).resolve().parents[2]
MISSION = str(ROOT / "mission_files" / "line_arc_turn.toml")
LONG_MISSION = str(ROOT / "mission_files" / "wall_run_24h.toml")
MISSING_DIR = "/nonexistent_dir_rovpilot_test"


def rovpilot(*args: str, env: dict[str, str] | None = None,
             cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``python -m rovpilot ARGS`` with this checkout first on the path."""
    full_env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.run([sys.executable, "-m", "rovpilot", *args], capture_output=True,
                          text=True, check=False, env=full_env, cwd=cwd, timeout=240)


def assert_user_error(proc: subprocess.CompletedProcess[str], code: int, *words: str) -> None:
    """Exit ``code``, no traceback, the last stderr line names the problem."""
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    for word in words:
        assert word in last, (word, last)


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    write_synthetic_run(path, 0.01, offset=(0.02, 0.0, 0.0))
    return path


@pytest.mark.parametrize(("args", "words"), [
    (["--control-rate", "0"], ["--control-rate", "must be > 0"]),
    (["--plant-rate", "7"], ["whole multiple", "--control-rate"]),
    (["--duration", "-1"], ["--duration", "must be > 0"]),
    (["--K", "-3"], ["--K", "must be >= 0"]),
    (["--record-every", "0"], ["--record-every", "must be >= 1"]),
    (["--perturb", "500"], ["--perturb", "must be <= 100"]),
    (["--duration", "nan"], ["--duration", "finite"]),
    (["--log", f"{MISSING_DIR}/x.mcap"], ["--log", "does not exist"]),
    (["--log", "/proc/x.mcap"], ["--log", "not writable"]),
])
def test_sim_refuses_bad_numbers_and_paths(args: list[str], words: list[str]) -> None:
    if "/proc/x.mcap" in args and not Path("/proc/self").exists():
        pytest.skip("needs Linux /proc as an unwritable directory")
    proc = rovpilot("sim", MISSION, "--no-progress", *args)
    assert_user_error(proc, 2, *words)
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr  # one line, no usage dump
    assert "flying" not in proc.stderr  # refused before any work started
    assert not Path(MISSING_DIR).exists()  # and no directory made at the filesystem root


def test_sim_default_log_folder_must_be_writable() -> None:
    if not Path("/proc/self").exists():
        pytest.skip("needs Linux /proc as an unwritable directory")
    assert_user_error(rovpilot("sim", MISSION, cwd=Path("/proc")), 2, "default log folder",
                      "/proc", "not writable")


def test_compare_refuses_a_negative_duration() -> None:
    assert_user_error(rovpilot("compare", "paper-table2", "--duration", "-1"), 2,
                      "--duration", "must be > 0")


@pytest.mark.parametrize(("output", "words"), [
    (f"{MISSING_DIR}/p.png", ["-o", "does not exist"]),
    ("p.xyz", ["-o", "unknown format '.xyz'"]),
])
def test_mission_plot_checks_its_output(tmp_path: Path, output: str, words: list[str]) -> None:
    assert_user_error(rovpilot("mission", "plot", MISSION, "-o", output, cwd=tmp_path), 2,
                      "rovpilot mission plot:", *words)


def test_mission_plot_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "p.png"
    proc = rovpilot("mission", "plot", MISSION, "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_analyze_plot_into_a_file_or_unwritable_dir(tmp_path: Path, log: Path) -> None:
    a_file = tmp_path / "taken"
    a_file.write_text("x")
    assert_user_error(rovpilot("analyze", str(log), "--plot", str(a_file)), 2,
                      "--plot", "is not a directory")
    if Path("/proc/self").exists():
        assert_user_error(rovpilot("analyze", str(log), "--plot", "/proc/plots"), 2,
                          "--plot", "not writable")


@pytest.mark.parametrize("workers", ["0", "-2", "two"])
def test_analyze_refuses_a_worker_count_that_is_not_a_positive_integer(
        log: Path, workers: str) -> None:
    assert_user_error(rovpilot("analyze", str(log), "--workers", workers), 2, "--workers")


def test_logs_that_cannot_be_used_exit_2_everywhere(tmp_path: Path) -> None:
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    toml = tmp_path / "mission.mcap"
    toml.write_text('format = 1\nname = "x"\n')
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    missing = tmp_path / "missing.mcap"
    for path, words in ((text, ["not an MCAP file"]), (toml, ["not an MCAP file"]),
                        (empty, ["empty"]), (missing, ["no such file"])):
        assert_user_error(rovpilot("log", "info", str(path)), 2, "rovpilot log info:", *words)
        assert_user_error(rovpilot("analyze", "--no-progress", str(path)), 2,
                          "rovpilot analyze:", *words)
    assert_user_error(rovpilot("log", "check", str(missing)), 2, "no MCAP file there")
    proc = rovpilot("log", "check", str(text))  # check judges what exists: FAILED
    assert proc.returncode == 1 and "not an MCAP file" in proc.stdout


def test_analyze_a_folder_of_run_folders(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    old, new = logs / "a-old", logs / "b-new"
    old.mkdir(parents=True)
    new.mkdir()
    write_synthetic_run(old / "run_0000.mcap", 0.005, offset=(0.01, 0.0, 0.0))
    write_synthetic_run(new / "run_0000.mcap", 0.005, offset=(0.03, 0.0, 0.0))
    os.utime(old / "run_0000.mcap", (1e9, 1e9))  # a-old is older whatever the names say
    proc = rovpilot("analyze", "--no-progress", str(logs))
    assert proc.returncode == 0, proc.stderr
    assert "2 run folders; using the newest, b-new" in proc.stderr
    assert "0.0300" in proc.stdout
    proc = rovpilot("analyze", "--no-progress", "--all-runs", str(logs))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.index("b-new") < proc.stdout.index("a-old")
    proc = rovpilot("log", "check", str(logs))
    assert proc.returncode == 0 and "b-new" in proc.stdout and "a-old" not in proc.stdout
    empty = tmp_path / "nothing"
    empty.mkdir()
    assert_user_error(rovpilot("analyze", str(empty)), 2, "no MCAP files and no run folders")
    assert_user_error(rovpilot("log", "check", str(empty)), 2, "no run folders")


def test_a_closed_pipe_is_quiet() -> None:
    """``mission show ... --spans | head -1``: no BrokenPipeError, exit 141 as Unix tools."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "rovpilot", "mission", "show", LONG_MISSION,
                             "--spans"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env)
    assert proc.stdout is not None and proc.stderr is not None
    first = proc.stdout.readline()
    proc.stdout.close()  # like head -1
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141
    assert first.startswith(b"mission")
    assert "Traceback" not in err and "BrokenPipe" not in err


def test_tune_never_writes_into_the_package(tmp_path: Path) -> None:
    inside = ROOT / "rovpilot" / "control" / "presets" / "tuned.toml"
    assert_user_error(rovpilot("tune", "--output", str(inside)), 2, "installed rovpilot",
                      "read-only")
    taken = tmp_path / "mine.toml"
    taken.write_text("# mine\n")
    assert_user_error(rovpilot("tune", "--output", str(taken)), 2, "exists", "--force")
    assert taken.read_text() == "# mine\n"


def test_tune_regenerates_a_shipped_preset_only_in_a_checkout_with_force() -> None:
    from rovpilot.cli import tune
    from rovpilot.cli.common import UserError

    target = tune.package_dir() / "control" / "presets" / "zz-not-written.toml"
    with pytest.raises(UserError, match="read-only"):
        tune.check_target(target, force=False)
    if tune.is_source_checkout():
        assert tune.check_target(target, force=True) == target
        assert not target.exists()  # checked, not written


def test_tune_defaults_to_the_user_config_dir(monkeypatch: pytest.MonkeyPatch,
                                              tmp_path: Path) -> None:
    from rovpilot.cli import tune

    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    assert tune.default_output() == tmp_path / "cfg" / "rovpilot" / "gains" / "tuned.toml"
    assert not tune.default_output().is_relative_to(tune.package_dir())


def test_report_page_and_plots(tmp_path: Path, log: Path) -> None:
    for name in ("page.png", "page.pdf"):
        out = tmp_path / name
        proc = rovpilot("analyze", "--no-progress", str(log), "--report", str(out))
        assert proc.returncode == 0, proc.stderr
        assert out.read_bytes()[:4] in (b"\x89PNG", b"%PDF")
    assert_user_error(rovpilot("analyze", str(log), "--report", str(tmp_path / "r.doc")), 2,
                      "--report", "unknown format")


def test_sitl_numbers_have_ranges() -> None:
    proc = rovpilot("sitl", "--sysid", "300")
    assert_user_error(proc, 2, "--sysid", "must be <= 255")
    assert len(proc.stderr.strip().splitlines()) == 1


def test_bench_help_reads_as_sentences() -> None:
    proc = rovpilot("bench", "--help")
    assert proc.returncode == 0
    assert "``" not in proc.stdout
    assert "Recorder benchmark" in proc.stdout
    assert_user_error(rovpilot("bench", "plant", "--steps", "0"), 2, "--steps",
                      "must be >= 1")


@pytest.mark.parametrize(("args", "code", "words"), [
    (["run", "--idle", MISSION], 2, ("--idle takes no mission file",)),
    (["run"], 2, ("a mission file is needed",)),
    (["run", "--idle", "--vehicle", "nope"], 2, ("unknown vehicle preset",)),
    (["run", "--idle", "--gains", "/nonexistent_gains.toml"], 2, ("cannot read",)),
    (["run", "--idle", "--controller", "lqr"], 2, ("service.controller",)),
    (["run", MISSION, "--config", "/nonexistent_config.toml"], 2, ("cannot read",)),
    (["run", "--idle", "--duration", "60"], 2, ("--duration is for one mission file",)),
    (["run", MISSION, "--duration", "0"], 2, ("--duration",)),
    (["mission", "upload", "/nonexistent.toml", "--connect", "udpout:127.0.0.1:9"], 2,
     ("no such file",)),
    (["mission", "list", "--connect", "http://x"], 2, ("http://x",)),
    (["mission", "start", "a.toml", "--connect", "udpout:127.0.0.1:9", "--timeout", "0.5"], 3,
     ()),
])
def test_service_and_shore_command_errors(args: list[str], code: int,
                                          words: tuple[str, ...]) -> None:
    proc = rovpilot(*args)
    if code == 3:  # nobody there: the answer that never came is said on stdout
        assert proc.returncode == 3 and "no HEARTBEAT from component 191" in proc.stdout
        return
    assert_user_error(proc, code, *words)
