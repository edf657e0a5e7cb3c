"""Replay into a stand never moves the arm by default: the actuator and command topics are held
back unless named exactly, and refused while an arm driver is alive on the bus."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from swingstrike.msgs import (ArmSetpoint, ArmState, ExperimentCommand, Heartbeat, LogLine,
                              MotionEstimate, StrikePlan)
from swingstrike.logs.writer import Recorder
from swingstrike.runtime import topics
from swingstrike.runtime.bus import open_session
from swingstrike.runtime.config import BusConfig
from swingstrike.logs.segments import LogError
from swingstrike.tools.replay_bus import find_live_arm_driver
from swingstrike.tools.replay_source import ReplaySource, Selection, iter_log
from swingstrike.tools.replay_topics import HELD_ACTUATOR, is_actuator_topic, topic_matches

from conftest import REPO, free_port, launch_file

ACTUATORS = ["ss/arm/setpoint", "ss/arm/state", "ss/experiment/command", "ss/planner/plan"]
T0 = 4_000_000_000_000


def _stand_log(path: Path) -> Path:
    """What a live stand records: the arm's and experiment's topics, an estimate, system topics."""
    rec = Recorder(path, chunk_bytes=1 << 20)
    for i in range(20):
        t = T0 + i * 10_000_000
        for topic, msg in ((topics.SETPOINT, ArmSetpoint(t_ns=t)),
                           (topics.ARM_STATE, ArmState(t_ns=t)),
                           (topics.PLAN, StrikePlan(t_ns=t)),
                           (topics.COMMAND, ExperimentCommand(t_ns=t)),
                           (topics.MOTION, MotionEstimate(t_ns=t)),
                           ("ss/heartbeat/sim_stand", Heartbeat(t_ns=t, process="sim_stand")),
                           ("ss/log/sim_stand", LogLine(t_ns=t, text="x"))):
            rec.write(topic, msg.DESCRIPTOR.full_name, msg.SerializeToString(), t + 1000, t)
    rec.close()
    return path


def _replayed(source: ReplaySource) -> list[str]:
    return sorted(t.topic for t in source.replayed)


def test_the_actuator_topics_are_the_ones_that_command_the_arm_or_the_experiment() -> None:
    assert sorted(topics.ACTUATOR_TOPICS) == ACTUATORS
    assert all(is_actuator_topic(t) for t in ACTUATORS)
    assert not any(is_actuator_topic(t) for t in (topics.MOTION, topics.OBSERVATIONS,
                                                  "ss/arm", "ss/arm/setpoint/x", "ss/**"))
    assert topics.ARM_DRIVER_PROCESSES == ("sim_stand",)


def test_held_back_by_default_and_under_any_wildcard(tmp_path: Path) -> None:
    log = _stand_log(tmp_path / "stand.mcap")
    for patterns in ((), ("ss/**",), ("ss/arm/*", "ss/estimator/motion"), ("ss/*/*",),
                     ("ss/arm/setpoin?", "ss/estimator/**"), ("ss/arm/[s]etpoint", "ss/**")):
        source = ReplaySource(log, Selection(topics=patterns, hold_back_actuators=True))
        assert _replayed(source) == ["ss/estimator/motion"], patterns
        chosen = [a for a in ACTUATORS
                  if not patterns or any(topic_matches(p, a) for p in patterns)]
        held = {t.topic: t.held_back for t in source.held_back}
        assert [t for t, why in held.items() if why == HELD_ACTUATOR] == chosen, patterns
        summary = source.summary()
        assert f"held back ({HELD_ACTUATOR}): {', '.join(chosen)}" in summary, summary
        assert "replayed: ss/estimator/motion (20)" in summary
        assert [m.topic for m in source.messages()] == ["ss/estimator/motion"] * 20
    # only actuator topics chosen, none named: nothing to replay, and the error says why
    with pytest.raises(LogError, match=r"nothing to replay: .*ss/arm/setpoint \(actuator or "
                                       r"command topic: name it exactly in --topics\)"):
        ReplaySource(log, Selection(topics=("ss/arm/**",), hold_back_actuators=True))


def test_named_exactly_they_are_replayed(tmp_path: Path) -> None:
    log = _stand_log(tmp_path / "stand.mcap")
    source = ReplaySource(log, Selection(topics=("ss/arm/setpoint", "ss/estimator/motion"),
                                         hold_back_actuators=True))
    assert _replayed(source) == ["ss/arm/setpoint", "ss/estimator/motion"]
    assert not any(t.held_back == HELD_ACTUATOR for t in source.topics)
    source = ReplaySource(log, Selection(topics=tuple(ACTUATORS), hold_back_actuators=True))
    assert _replayed(source) == ACTUATORS
    assert {m.topic for m in source.messages()} == set(ACTUATORS)
    # --exclude still wins over a name
    source = ReplaySource(log, Selection(topics=("ss/arm/setpoint", "ss/arm/state"),
                                         exclude=("ss/arm/state",), hold_back_actuators=True))
    assert _replayed(source) == ["ss/arm/setpoint"]
    assert "excluded (--exclude): ss/arm/state" in source.summary()


def test_reading_a_log_and_replace_keep_every_topic(tmp_path: Path) -> None:
    """Without hold_back_actuators (iter_log, --replace's private hub) nothing changes."""
    log = _stand_log(tmp_path / "stand.mcap")
    assert _replayed(ReplaySource(log)) == sorted(ACTUATORS + ["ss/estimator/motion"])
    assert len(list(iter_log(log))) == 5 * 20


def _swingstrike(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "swingstrike", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def _peer(listen: str | None = None, connect: str | None = None) -> zenoh.Session:
    """A session of the stand's own config: the hub on ``listen``, or a peer of ``connect``."""
    if listen:
        return open_session(BusConfig(hub=listen), hub=True)
    return open_session(BusConfig(hub=connect or f"tcp/127.0.0.1:{free_port()}"))


class _Bus:
    """A hub session that records what arrives on ss/**, with a launch file for it."""

    def __init__(self, tmp_path: Path) -> None:
        self.launch, self.hub = launch_file(tmp_path)
        self.session = _peer(listen=self.hub)
        self.received: list[str] = []
        self.sub = self.session.declare_subscriber(
            "ss/**", lambda s: self.received.append(str(s.key_expr)))

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


@pytest.fixture
def bus(tmp_path: Path):
    b = _Bus(tmp_path)
    yield b
    b.close()


@pytest.mark.integration
def test_default_replay_into_a_stand_publishes_no_actuator_topic(tmp_path: Path, bus) -> None:
    log = _stand_log(tmp_path / "stand.mcap")
    res = _swingstrike("replay", str(log), "--launch", str(bus.launch), "--rate", "0", "--wait", "1")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"held back ({HELD_ACTUATOR}): {', '.join(ACTUATORS)}" in res.stdout, res.stdout
    assert "replayed 20 messages on 1 topics" in res.stdout
    deadline = time.monotonic() + 5
    while len(bus.received) < 20 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.2)
    assert set(bus.received) == {"ss/estimator/motion"} and len(bus.received) == 20
    quiet = _swingstrike("replay", str(log), "--launch", str(bus.launch), "--rate", "0",
                         "--wait", "0", "--quiet")
    assert quiet.returncode == 0 and f"held back ({HELD_ACTUATOR})" in quiet.stdout


@pytest.mark.integration
def test_named_actuator_topics_are_refused_while_an_arm_driver_lives(tmp_path: Path, bus) -> None:
    """A liveliness token of the arm driver, or only its heartbeat: one-line error, exit 2,
    nothing published; with no driver the named topic is replayed after the short look."""
    log = _stand_log(tmp_path / "stand.mcap")
    args = ("replay", str(log), "--launch", str(bus.launch), "--rate", "0", "--wait", "1",
            "--topics", "ss/arm/setpoint", "ss/estimator/motion")
    token = bus.session.liveliness().declare_token("ss/alive/sim_stand")
    try:
        t = time.monotonic()
        res = _swingstrike(*args)
        took_s = time.monotonic() - t
    finally:
        token.undeclare()
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: refusing to replay ss/arm/setpoint: "
                                                   "a live arm driver is on the bus"), res.stderr
    assert "liveliness token ss/alive/sim_stand" in lines[0] and "nothing was published" in lines[0]
    time.sleep(0.3)
    assert bus.received == []
    print(f"refused after {took_s:.2f} s")

    # the driver's heartbeat alone (a stand whose token has not reached us)
    stop = threading.Event()

    def beat() -> None:
        pub = bus.session.declare_publisher("ss/heartbeat/sim_stand")
        while not stop.is_set():
            pub.put(Heartbeat(process="sim_stand", pid=4242).SerializeToString())
            stop.wait(0.5)
        pub.undeclare()

    beater = threading.Thread(target=beat, daemon=True)
    beater.start()
    try:
        res = _swingstrike(*args)
    finally:
        stop.set()
        beater.join(5)
    assert res.returncode == 2 and "heartbeat of sim_stand (pid 4242)" in res.stderr, res.stderr
    time.sleep(0.3)
    assert set(bus.received) <= {"ss/heartbeat/sim_stand"}
    bus.received.clear()

    # no arm driver: the named actuator topic is replayed
    res = _swingstrike(*args)
    assert res.returncode == 0, res.stdout + res.stderr
    deadline = time.monotonic() + 5
    while len(bus.received) < 40 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert sorted(set(bus.received)) == ["ss/arm/setpoint", "ss/estimator/motion"]


@pytest.mark.integration
def test_find_live_arm_driver_sees_live_arm_state_and_is_bounded(tmp_path: Path) -> None:
    hub = f"tcp/127.0.0.1:{free_port()}"
    driver = _peer(listen=hub)
    looker = _peer(connect=hub)
    try:
        t = time.monotonic()
        assert find_live_arm_driver(looker, 0.8) is None
        assert 0.75 < time.monotonic() - t < 1.5
        stop = threading.Event()
        pub = driver.declare_publisher("ss/arm/state")

        def states() -> None:
            while not stop.is_set():
                pub.put(ArmState().SerializeToString())
                stop.wait(0.01)

        thread = threading.Thread(target=states, daemon=True)
        thread.start()
        try:
            t = time.monotonic()
            assert find_live_arm_driver(looker, 1.5) == "live samples on ss/arm/state"
            assert time.monotonic() - t < 1.0
        finally:
            stop.set()
            thread.join(5)
            pub.undeclare()
        with pytest.raises(ValueError, match="window_s"):
            find_live_arm_driver(looker, 0)
    finally:
        looker.close()
        driver.close()
