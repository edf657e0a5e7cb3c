"""The bus side of replay: a zenoh session that republishes the recorded samples, and the
guard that refuses the actuator topics while an arm driver is alive on the bus.
"""

from __future__ import annotations

import time
import threading
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

from google.protobuf.message import DecodeError

from swingstrike.runtime import topics as keys
from swingstrike.tools.replay_source import LoggedMessage, ReplayTopic

if TYPE_CHECKING:
    import zenoh

    from swingstrike.runtime.bus import TypedPublisher
    from swingstrike.runtime.config import BusConfig

FRAME_SCHEMA = "swingstrike.Frame"
# How long replay looks for a live arm driver before publishing actuator topics, s: longer
# than the 1 s heartbeat period, so a live driver's heartbeat is seen even when its
# liveliness token is slow to arrive.
ARM_DRIVER_PROBE_S = 1.5


class ReplayError(ValueError):
    """Replay cannot start as asked (bus, options); the message is one line."""


def find_live_arm_driver(session: zenoh.Session, window_s: float = ARM_DRIVER_PROBE_S
                         ) -> str | None:
    """What shows an arm driver alive on the bus, or None after ``window_s`` of looking.

    An arm driver (topics.ARM_DRIVER_PROCESSES: the simulated stand) is alive when its
    liveliness token ``ss/alive/NAME`` is declared, its heartbeat ``ss/heartbeat/NAME``
    arrives, or anyone publishes ``ss/arm/state``. Returns as soon as one is seen; only
    subscribes (publishes nothing).
    """
    if not 0 < window_s <= 10:
        raise ValueError(f"window_s must be in (0, 10] s, got {window_s}")
    import zenoh  # noqa: PLC0415

    from swingstrike.msgs import Heartbeat  # noqa: PLC0415

    seen: list[str] = []
    found = threading.Event()

    def saw(what: str) -> None:
        seen.append(what)
        found.set()

    def on_alive(sample: zenoh.Sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        if sample.kind == zenoh.SampleKind.PUT and name in keys.ARM_DRIVER_PROCESSES:
            saw(f"liveliness token {sample.key_expr}")

    def on_heartbeat(sample: zenoh.Sample) -> None:
        try:
            hb = Heartbeat.FromString(sample.payload.to_bytes())
            saw(f"heartbeat of {hb.process or sample.key_expr} (pid {hb.pid})")
        except DecodeError:
            saw(f"heartbeat on {sample.key_expr}")

    def on_arm_state(sample: zenoh.Sample) -> None:
        saw(f"live samples on {sample.key_expr}")

    subs = [session.liveliness().declare_subscriber(keys.ALIVE.format(process="*"), on_alive,
                                                    history=True),
            session.declare_subscriber(keys.ARM_STATE, on_arm_state)]
    subs += [session.declare_subscriber(keys.HEARTBEAT.format(process=name), on_heartbeat)
             for name in keys.ARM_DRIVER_PROCESSES]
    try:
        found.wait(window_s)
    finally:
        for sub in subs:
            try:
                sub.undeclare()
            except Exception:  # noqa: BLE001 - looking must not fail the replay
                pass
    return seen[0] if seen else None


def arm_driver_guard(actuator_topics: list[str], hub: str,
                     window_s: float = ARM_DRIVER_PROBE_S) -> Callable[[zenoh.Session], None]:
    """A BusOutput guard that raises ReplayError when an arm driver is alive on the bus."""
    def guard(session: zenoh.Session) -> None:
        what = find_live_arm_driver(session, window_s)
        if what is not None:
            raise ReplayError(f"refusing to replay {', '.join(actuator_topics)}: a live arm "
                              f"driver is on the bus at {hub} ({what}); nothing was published. "
                              "Stop the stand's arm driver first, or leave these topics out")
    return guard


class BusOutput:
    """A zenoh session of its own that republishes each topic with its schema encoding and data time.

    ``guard(session)``, when given, runs on the open session before any publisher is declared;
    it raises ReplayError to refuse (the session is then closed, nothing was published).
    """

    def __init__(self, bus: BusConfig, topics: Iterable[ReplayTopic], *, hub_listen: bool = False,
                 connect_timeout_s: float = 2.0, shm: bool = False, linger_s: float = 1.0,
                 guard: Callable[[zenoh.Session], None] | None = None) -> None:
        import json  # noqa: PLC0415

        import zenoh  # noqa: PLC0415

        from swingstrike.msgs import message_class  # noqa: PLC0415
        from swingstrike.runtime.bus import TypedPublisher, zenoh_config  # noqa: PLC0415

        conf = zenoh_config(bus, hub=hub_listen)
        if not hub_listen:
            conf.insert_json5("connect/exit_on_failure", json.dumps(True))
            conf.insert_json5("connect/timeout_ms", json.dumps(int(connect_timeout_s * 1000)))
        try:
            self.session: zenoh.Session = zenoh.open(conf)
        except zenoh.ZError as exc:
            if hub_listen:
                raise ReplayError(f"cannot listen on {bus.hub} ({str(exc).split(' at ')[0]}); "
                                  "is a stand running there? Drop --hub-listen to join it") from None
            raise ReplayError(f"no hub listening on {bus.hub}: start the stand (swingstrike run) "
                              "or pass --hub-listen to be the hub") from None
        if guard is not None:
            try:
                guard(self.session)
            except BaseException:
                self.session.close()
                raise
        self.linger_s = linger_s
        self.warnings: list[str] = []
        self.publishers: dict[tuple[str, str], TypedPublisher] = {}
        for t in topics:
            pool = (bus.shm_pool_bytes if shm and bus.shared_memory and t.schema == FRAME_SCHEMA
                    else 0)
            try:
                self.publishers[(t.topic, t.schema)] = TypedPublisher(
                    self.session, t.topic, message_class(t.schema), shm_pool_bytes=pool)
            except zenoh.ZError as exc:
                t.skipped = f"not a valid zenoh key ({str(exc).split(' at ')[0]})"
                self.warnings.append(f"{t.topic}: {t.skipped}; topic skipped")

    def wait_for_subscribers(self, timeout_s: float, settle_s: float = 0.1,
                             stop: Callable[[], bool] = lambda: False) -> int:
        """Wait until some topic has a subscriber (or the timeout, or ``stop()``); returns how many have one."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and self.matched() == 0 and not stop():
            time.sleep(0.01)
        if self.matched():
            time.sleep(settle_s)   # declarations of the other subscribers arrive together
        return self.matched()

    def matched(self) -> int:
        return sum(p._pub.matching_status.matching for p in self.publishers.values())

    def publish(self, m: LoggedMessage) -> None:
        pub = self.publishers.get((m.topic, m.schema))
        if pub is not None:
            pub.put_bytes(m.data, m.publish_time_ns)

    def close(self) -> None:
        """Close the session; after shared-memory sends, first give receivers ``linger_s`` to read them.

        A shared-memory sample is a reference into this process's segment: a receiver that
        has not read it when the segment goes away loses it.
        """
        if any(p._shm is not None and p.sent for p in self.publishers.values()):
            time.sleep(self.linger_s)
        for p in self.publishers.values():
            try:
                p.undeclare()
            except Exception:  # noqa: BLE001 - closing must finish
                pass
        self.session.close()
