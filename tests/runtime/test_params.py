"""Typed, strict process params (swingstrike.runtime.params) and the timer-period guard."""

from __future__ import annotations

import io
import math
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from rich.console import Console

from swingstrike.runtime import process as process_mod
from swingstrike.runtime.config import BusConfig, LaunchError, ProcessConfig, load_launch
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import (Param, ParamsError, ParamSpec, dataclass_table,
                                        declared_params, parse_assignment)
from swingstrike.tools.params_doc import markdown, process_modules
from swingstrike.supervisor import Supervisor

from conftest import FAKE_LAUNCH, REPO, client, free_port, launch_file

SPEC = ParamSpec(
    "probe",
    Param("rate_hz", float, 100.0, "rate, Hz", gt=0.0, le=1000.0),
    Param("count", int, 3, "a count", ge=0),
    Param("enabled", bool, True, "a switch"),
    Param("mode", str, "a", "a choice", choices=("a", "b")),
    Param("path", str, None, "optional path"),
    Param("names", list, [], "names", items=str, choices=("x", "y")),
    Param("device", (str, int), "0", "index or path"),
)


def refused(values: dict, process: str | None = None) -> str:
    with pytest.raises(ParamsError) as info:
        SPEC.check(values, process=process)
    text = str(info.value)
    assert "\n" not in text
    return text


# -- the checker ----------------------------------------------------------------------------
def test_defaults_are_filled_in_and_types_converted() -> None:
    assert SPEC.check({}) == {"rate_hz": 100.0, "count": 3, "enabled": True, "mode": "a",
                              "path": None, "names": [], "device": "0"}
    got = SPEC.check({"rate_hz": 50, "names": ["y"], "device": 2, "path": "p.toml"})
    assert got["rate_hz"] == 50.0 and isinstance(got["rate_hz"], float)
    assert got["names"] == ["y"] and got["device"] == 2 and got["path"] == "p.toml"
    assert SPEC.check(got) == got                       # idempotent
    first, second = SPEC.check({}), SPEC.check({})
    first["names"].append("x")
    assert second["names"] == []                         # defaults are not shared


def test_unknown_keys_are_refused_naming_process_key_and_the_valid_ones() -> None:
    text = refused({"rate": 5}, process="sequencer")
    assert text.startswith("sequencer: unknown param rate")
    assert "count, device, enabled, mode, names, path, rate_hz" in text
    assert refused({"a": 1, "b": 2}).startswith("probe: unknown params a, b")


@pytest.mark.parametrize("value, wanted", [
    (True, True), (False, False), ("true", True), ("False", False), ("FALSE", False),
    (" True ", True),
])
def test_booleans_take_real_booleans_and_the_strings_true_false(value, wanted) -> None:
    assert SPEC.check({"enabled": value})["enabled"] is wanted


@pytest.mark.parametrize("value", ["maybe", "yes", "0", "", 1, 0, 1.0, None, [True]])
def test_anything_else_is_not_a_boolean(value) -> None:
    text = refused({"enabled": value}, process="tracker")
    assert text.startswith(f"tracker: bad param enabled = {value!r}: must be true or false")


@pytest.mark.parametrize("key, value", [
    ("rate_hz", "100"), ("rate_hz", True), ("rate_hz", None), ("rate_hz", [1.0]),
    ("count", 2.0), ("count", "2"), ("count", False),
    ("mode", 1), ("path", 3), ("names", "x"), ("names", [1]), ("device", 1.5),
])
def test_wrong_types_are_refused(key: str, value) -> None:
    text = refused({key: value})
    assert text.startswith(f"probe: bad param {key} = {value!r}: must be ")


@pytest.mark.parametrize("key, value, allowed", [
    ("rate_hz", 0, "a finite number > 0 and <= 1000"),
    ("rate_hz", -1, "a finite number > 0 and <= 1000"),
    ("rate_hz", 1000.5, "a finite number > 0 and <= 1000"),
    ("rate_hz", math.nan, "a finite number > 0 and <= 1000"),
    ("rate_hz", math.inf, "a finite number > 0 and <= 1000"),
    ("rate_hz", 10**400, "a finite number > 0 and <= 1000"),
    ("count", -1, "an integer >= 0"),
    ("mode", "c", 'one of "a", "b"'),
    ("names", ["x", "z"], 'a list of strings, each one of "x", "y"'),
])
def test_out_of_range_values_are_refused_saying_what_is_allowed(key, value, allowed) -> None:
    assert refused({key: value}) == f"probe: bad param {key} = {value!r}: must be {allowed}"


def test_none_means_unset_only_where_the_default_is_none() -> None:
    assert SPEC.check({"path": None})["path"] is None
    assert "or unset" in refused({"path": 1})
    refused({"mode": None})


def test_tables_are_checked_through_their_config_class() -> None:
    from swingstrike.vision.config import TrackerConfig

    spec = ParamSpec("tracker", Param("tracker", dict, {}, "overrides",
                                      check=dataclass_table(TrackerConfig)))
    got = spec.check({"tracker": {"subpixel": "false", "strip_run_fraction": [0.4, 1.5]}})
    assert got["tracker"] == {"subpixel": False, "strip_run_fraction": (0.4, 1.5)}
    for bad, why in (({"nope": 1}, "TrackerConfig has no field nope"),
                     ({"n_balls": 9}, "n_balls must be an integer in 1..4"),
                     ({"subpixel": "maybe"}, "subpixel must be true or false"),
                     ({"ball_contrast_grey": "64"}, "ball_contrast_grey must be a finite number")):
        with pytest.raises(ParamsError, match=why):
            spec.check({"tracker": bad})
    with pytest.raises(ParamsError, match="must be a table of TrackerConfig fields"):
        spec.check({"tracker": 3})


def test_a_declaration_must_accept_its_own_defaults() -> None:
    with pytest.raises(ValueError, match="default of rate_hz"):
        ParamSpec("bad", Param("rate_hz", float, 0.0, "rate", gt=0.0))
    with pytest.raises(ValueError, match="declared twice"):
        ParamSpec("bad", Param("a", int, 1, ""), Param("a", int, 2, ""))


def test_assignments_parse_as_json_else_as_a_plain_string() -> None:
    assert parse_assignment("rate_hz=0") == ("rate_hz", 0)
    assert parse_assignment('operation="target"') == ("operation", "target")
    assert parse_assignment("operation=target") == ("operation", "target")
    assert parse_assignment("annotations=False") == ("annotations", "False")
    assert parse_assignment("annotations=false") == ("annotations", False)
    assert parse_assignment("x=NaN")[1] != parse_assignment("x=NaN")[1]   # a float NaN
    with pytest.raises(ParamsError, match="expected KEY=VALUE"):
        parse_assignment("rate_hz")


# -- every process module -------------------------------------------------------------------
@pytest.fixture(scope="module")
def modules() -> list[str]:
    return process_modules()


def test_every_process_module_declares_its_params(modules: list[str]) -> None:
    assert {"swingstrike.procs." + n for n in (
        "recorder", "sim_stand", "grabber", "tracker", "estimator", "planner", "sequencer",
        "scene", "experiment")} == set(modules)      # the test fakes live in tests/fakes
    for name in modules:
        spec = declared_params(name)
        assert spec.params, name
        assert all(p.doc for p in spec), name
        spec.check({})                                   # the defaults pass


@pytest.mark.parametrize("launch", [REPO / "launch.toml", FAKE_LAUNCH],
                         ids=["launch.toml", "fake.toml"])
def test_each_declaration_accepts_the_launch_files_own_params(launch: Path) -> None:
    for proc in load_launch(launch).processes:
        checked = declared_params(proc.module).check(proc.params, process=proc.name)
        for key, value in proc.params.items():
            assert checked[key] == value, (proc.name, key)


def test_launch_toml_params_keep_todays_values() -> None:
    """What the processes got before the declarations, for launch.toml's own params."""
    launch = load_launch(REPO / "launch.toml")
    seq = declared_params("swingstrike.procs.sequencer").check(launch.process("sequencer").params)
    assert (seq["rate_hz"], seq["stale_estimate_s"], seq["limit_margin"]) == (100.0, 0.5, 1e-6)
    trk = declared_params("swingstrike.procs.tracker").check(launch.process("tracker").params)
    assert (trk["annotations"], trk["use_estimator"], trk["frames"]) == (True, True, "latest")
    rec = declared_params("swingstrike.procs.recorder").check(launch.process("recorder").params)
    assert (rec["flush_period_s"], rec["chunk_bytes"], rec["zstd_level"]) == (0.5, 1 << 20, 1)


def overrides_in(*items: str) -> dict:
    return dict(parse_assignment(item) for item in items)


def test_the_overrides_swingstrike_run_passes_are_accepted() -> None:
    """--op target --trials 2 --seed 5 --summary F, and replay --replace's --set values."""
    experiment = overrides_in('operation="target"', "trials=2", "seed=5",
                              'summary="/tmp/s.json"')
    got = declared_params("swingstrike.procs.experiment").check(experiment)
    assert (got["operation"], got["trials"], got["seed"], got["summary"]) == \
        ("target", 2, 5, "/tmp/s.json")
    assert declared_params("swingstrike.procs.sim_stand").check(
        overrides_in('operation="target"', "field_rate_hz=1000")
    )["field_rate_hz"] == 1000.0
    assert declared_params("swingstrike.procs.tracker").check(
        overrides_in('frames="all"'))["frames"] == "all"
    assert declared_params("swingstrike.procs.planner").check(
        overrides_in('clock="data"'))["clock"] == "data"


def test_docs_params_md_is_current(modules: list[str]) -> None:
    page = (REPO / "docs" / "params.md").read_text()
    assert page == markdown(modules), \
        "docs/params.md is stale: python -m swingstrike.tools.params_doc > docs/params.md"


# -- process_main: the same check for a process started by hand -----------------------------
@pytest.mark.parametrize("param, why", [
    ("rate_hz=0", "publisher: bad param rate_hz = 0: must be a finite number > 0"),
    ("shm=maybe", "publisher: bad param shm = 'maybe': must be true or false"),
    ("nope=1", "publisher: unknown param nope"),
    ("rate_hz", "--param 'rate_hz': expected KEY=VALUE"),
])
def test_process_main_refuses_bad_params_before_the_node(param: str, why: str, monkeypatch,
                                                         capsys) -> None:
    from fakes import fake_publisher

    def no_node(*_a, **_k):
        raise AssertionError("the node was built despite bad params")

    monkeypatch.setattr(process_mod, "Node", no_node)
    code = process_mod.process_main(fake_publisher.setup,
                                    ["--launch", str(FAKE_LAUNCH), "--name", "publisher",
                                     "--param", param])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.count("\n") == 0 and why in err


def test_process_main_hands_setup_the_checked_params(monkeypatch) -> None:
    got = {}

    class FakeNode:
        def __init__(self, *_a, **_k):
            pass

        def __getattr__(self, name):
            raise _Stop

    class _Stop(Exception):
        pass

    def setup(_node, params):
        got.update(params)
        raise _Stop

    monkeypatch.setattr(process_mod, "Node", FakeNode)
    spec = declared_params("fakes.fake_publisher")
    with pytest.raises(_Stop):
        process_mod.process_main(setup, ["--launch", str(FAKE_LAUNCH), "--name", "publisher",
                                         "--param", "shm=False", "--param", "rate_hz=50"],
                                 params=spec)
    assert got == {"key": "ss/fake/probe", "rate_hz": 50.0, "payload_bytes": 64, "shm": False,
                   "crash_after_s": None, "setup_s": 0.0}


# -- the start gate: a run is refused before any process opens the bus ---------------------
def _run_supervisor(tmp_path: Path, extra: str = "", set_args: dict | None = None):
    """A real Supervisor.run() of the fake stand for 2 s, watched by a zenoh session of the
    test on its hub; (exit status or the ParamsError, its output, the liveliness tokens the
    session saw, the supervisor)."""
    path, hub = launch_file(tmp_path, extra=extra)
    out = io.StringIO()
    sup = Supervisor(load_launch(path), log_dir=tmp_path / "logs", run_id="r", duration_s=2.0,
                     console=Console(file=out, width=200), live=False, extra_args=set_args)
    seen: list[str] = []
    done = threading.Event()
    host, port = hub.removeprefix("tcp/").rsplit(":", 1)

    def watch() -> None:                 # joins the hub once the supervisor listens on it
        while not done.is_set():
            try:
                socket.create_connection((host, int(port)), timeout=0.2).close()
                break
            except OSError:
                done.wait(0.02)
        with client(hub) as session:
            session.liveliness().declare_subscriber(
                "ss/alive/*", lambda s: seen.append(str(s.key_expr)), history=True)
            done.wait()

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        result: int | ParamsError = sup.run()
    except ParamsError as exc:
        result = exc
    time.sleep(0.3)
    done.set()
    watcher.join(10.0)
    assert not any(c.alive for c in sup.children), "a child outlived the run"
    return result, out.getvalue(), seen, sup


def test_one_bad_override_refuses_the_run_before_any_process_opens_the_bus(tmp_path) -> None:
    result, out, seen, sup = _run_supervisor(
        tmp_path, set_args={"publisher": ["--param", "rate_hz=0"],
                            "consumer": ["--param", "work_us=5"]})
    assert isinstance(result, ParamsError), out
    assert str(result).startswith("publisher: bad param rate_hz = 0: must be a finite number > 0")
    assert "\n" not in str(result)
    assert seen == []                                      # no liveliness token, not one
    assert not (tmp_path / "logs").exists()                # nothing recorded
    assert all(c.pid is not None for c in sup.children)    # every one was started (gated)


def test_good_overrides_pass_the_gate_and_the_run_starts(tmp_path: Path) -> None:
    result, out, seen, _ = _run_supervisor(
        tmp_path, set_args={"publisher": ["--param", "shm=False"],
                            "consumer": ["--param", "work_us=5"]})
    assert result == 0, out
    assert "params of 3 processes checked in" in out
    assert {"ss/alive/recorder", "ss/alive/publisher", "ss/alive/consumer"} <= set(seen)


def test_a_process_module_that_cannot_start_refuses_the_run(tmp_path: Path) -> None:
    result, out, seen, _ = _run_supervisor(tmp_path, extra=(
        '[process.broken]\nmodule = "swingstrike.procs.no_such_process"\n'))
    assert isinstance(result, ParamsError), out
    assert str(result).startswith("broken: it ended (status 1) before checking its params")
    assert "No module named 'swingstrike.procs.no_such_process'" in str(result)
    assert seen == []


@pytest.mark.parametrize("after_s", [0.05, 0.3])
def test_a_stop_while_the_processes_start_is_a_clean_stop(tmp_path: Path, after_s: float) -> None:
    """Ctrl-C behind the start gates (the processes still importing, or at their gates)
    stops the run cleanly: every process ends unstarted, none opens the bus, none prints a
    traceback, the exit status is 0."""
    path, _ = launch_file(tmp_path)
    out = io.StringIO()
    sup = Supervisor(load_launch(path), log_dir=tmp_path / "logs", run_id="r", duration_s=5.0,
                     console=Console(file=out, width=200), live=False)
    stopper = threading.Timer(after_s, lambda: setattr(sup, "_signal", "SIGINT"))
    stopper.start()
    try:
        status = sup.run()
    finally:
        stopper.cancel()
    assert status == 0, out.getvalue()
    assert "SIGINT received while the processes started" in out.getvalue()
    assert "Traceback" not in out.getvalue() and "KeyboardInterrupt" not in out.getvalue()
    assert all(c.pid is not None and not c.alive for c in sup.children)
    assert all(c.heartbeat is None for c in sup.children)     # none came up
    assert not (tmp_path / "logs").exists()


def test_the_supervisor_itself_imports_no_process_module(tmp_path: Path) -> None:
    script = (
        "import sys\n"
        "from pathlib import Path\n"
        "from swingstrike.runtime.config import load_launch\n"
        "from swingstrike.supervisor import Supervisor\n"
        f"sup = Supervisor(load_launch({str(FAKE_LAUNCH)!r}), log_dir=Path('logs'), run_id='r')\n"
        "heavy = sorted(m for m in sys.modules if m.startswith('swingstrike.procs.')\n"
        "               or m in ('cv2', 'numba', 'pinocchio', 'scipy'))\n"
        "print(heavy)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_a_wrapper_module_uses_the_declaration_of_the_setup_it_reuses(tmp_path: Path,
                                                                       monkeypatch) -> None:
    (tmp_path / "traced_publisher.py").write_text(
        "from fakes import fake_publisher as fp\nsetup = fp.setup\n")
    (tmp_path / "traced_recorder.py").write_text(
        "from swingstrike.procs.recorder import setup\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert declared_params("traced_publisher") is declared_params("fakes.fake_publisher")
    assert declared_params("traced_recorder") is declared_params("swingstrike.procs.recorder")


def test_a_module_without_a_declaration_is_refused() -> None:
    with pytest.raises(ParamsError, match="declares no params"):
        declared_params(sys.modules[__name__])
    with pytest.raises(ParamsError, match="cannot import process module"):
        declared_params("swingstrike.procs.no_such_process")


# -- timers never spin ----------------------------------------------------------------------
@pytest.mark.parametrize("period", [0.0, -1.0, math.nan, math.inf, -math.inf, "0.5", True])
def test_a_timer_period_must_be_finite_and_positive(period) -> None:
    node = Node(ProcessConfig(name="probe", module="x"),
                BusConfig(hub=f"tcp/127.0.0.1:{free_port()}"), install_signal_handlers=False)
    try:
        with pytest.raises(ValueError, match="timer period must be a finite number"):
            node.every(period, lambda: None)
    finally:
        node.close()


@pytest.mark.parametrize("period", [0.0, -1.0, math.nan, math.inf])
def test_a_node_refuses_a_heartbeat_period_that_would_spin(period) -> None:
    with pytest.raises(ValueError, match="heartbeat_period_s"):
        Node(ProcessConfig(name="probe", module="x", heartbeat_period_s=period),
             BusConfig(hub=f"tcp/127.0.0.1:{free_port()}"), install_signal_handlers=False)


@pytest.mark.parametrize("line, why", [
    ("heartbeat_period_s = 0", "heartbeat_period_s must be > 0"),
    ("heartbeat_period_s = inf", "heartbeat_period_s must be a finite number"),
    ("restart_window_s = 0", "restart_window_s must be > 0"),
    ("restart_window_s = -5.0", "restart_window_s must be > 0"),
    ("restart_window_s = nan", "restart_window_s must be a finite number"),
    ('restart_window_s = "60"', "restart_window_s must be a finite number"),
    ("max_restarts = -1", "max_restarts must be >= 0"),
    ("max_restarts = 2.5", "max_restarts must be an integer"),
    ("max_restarts = true", "max_restarts must be an integer"),
    ('required = "false"', "required must be true or false"),
    ("stop_timeout_s = 0", "stop_timeout_s must be > 0"),
    ("params = 3", "params must be a table"),
])
def test_launch_file_process_settings_are_checked(tmp_path: Path, line: str, why: str) -> None:
    launch = tmp_path / "launch.toml"
    launch.write_text(f'[process.a]\nmodule = "m"\n{line}\n')
    with pytest.raises(LaunchError, match=why):
        load_launch(launch)


def test_restart_window_defaults_and_inherits(tmp_path: Path) -> None:
    launch = tmp_path / "launch.toml"
    launch.write_text('[defaults]\nrestart_window_s = 30.0\n'
                      '[process.a]\nmodule = "m"\n'
                      '[process.b]\nmodule = "m"\nrestart_window_s = 5\n')
    cfg = load_launch(launch)
    assert [p.restart_window_s for p in cfg.processes] == [30.0, 5]
    assert load_launch(REPO / "launch.toml").process("sequencer").restart_window_s == 60.0
    assert ProcessConfig(name="x", module="m").restart_window_s == 60.0
