"""Which recorded topics replay republishes: topic patterns, and the kinds held back by default.

A replay joins a stand that may be running, so some topics are left out unless asked for
(swingstrike.tools.replay_source.ReplaySource applies this): the actuator and command topics
(``topics.ACTUATOR_TOPICS``) unless named one by one, the system topics (heartbeats, logs,
liveliness) without ``--include-system``, and the recorder's Foxglove images of the frames
without ``--include-derived``.
"""

from __future__ import annotations

import re
from functools import lru_cache

from swingstrike.runtime import topics as keys

SYSTEM_PATTERNS = ("ss/heartbeat/**", "ss/log/**", "ss/alive/**")
# Written by the recorder beside each frame for Foxglove, never sent on the bus.
DERIVED_PATTERNS = ("ss/camera/*/image",)
DERIVED_SCHEMAS = ("foxglove.RawImage", "foxglove.CompressedImage")
# Why each kind of topic is held back, and what replays it (the summary and errors say so).
HELD_ACTUATOR = "moves the arm or drives the experiment: replayed only when named exactly in --topics"
HELD_SYSTEM = "system topic: --include-system"
HELD_DERIVED = "the recorder's Foxglove copy of the frames: --include-derived"


@lru_cache(maxsize=256)
def pattern_regex(pattern: str) -> re.Pattern[str]:
    """A topic pattern as a regex: ``*`` and ``?`` stay inside one ``/`` level, ``**`` crosses levels.

    So globs (``ss/camera/*/frames``, ``ss/log/*``) and zenoh key expressions
    (``ss/**``, ``ss/**/frames``) both mean what they say; ``[abc]`` classes work as in
    fnmatch. ``a/**`` also matches ``a`` itself, as in zenoh.
    """
    out: list[str] = []
    i, n = 0, len(pattern)
    while i < n:
        if pattern.startswith("/**", i) and (i + 3 == n or pattern[i + 3] == "/"):
            out.append("(?:/.*)?")
            i += 3
        elif pattern.startswith("**", i):
            out.append(".*")
            i += 2
        elif pattern[i] == "*":
            out.append("[^/]*")
            i += 1
        elif pattern[i] == "?":
            out.append("[^/]")
            i += 1
        elif pattern[i] == "[":
            j = i + 1
            if j < n and pattern[j] == "!":
                j += 1
            if j < n and pattern[j] == "]":
                j += 1
            k = pattern.find("]", j)
            if k < 0:
                out.append(re.escape("["))
                i += 1
                continue
            body = pattern[i + 1:k]
            if body.startswith("!"):
                body = "^" + body[1:]
            out.append("[" + body.replace("\\", "\\\\") + "]")
            i = k + 1
        else:
            out.append(re.escape(pattern[i]))
            i += 1
    return re.compile("".join(out) + r"\Z")


def topic_matches(pattern: str, topic: str) -> bool:
    return pattern_regex(pattern).match(topic) is not None


def is_system_topic(topic: str) -> bool:
    """Heartbeats, process logs and liveliness: not replayed unless asked for."""
    return any(topic_matches(p, topic) for p in SYSTEM_PATTERNS)


def is_actuator_topic(topic: str) -> bool:
    """Setpoints, arm state, strike plans, experiment commands (topics.ACTUATOR_TOPICS): what
    would move a live arm or drive a live experiment if replayed."""
    return topic in keys.ACTUATOR_TOPICS


def is_derived_topic(topic: str, schema: str) -> bool:
    """The recorder's Foxglove copy of a camera's frames (ss/camera/NAME/image): not bus traffic."""
    return schema in DERIVED_SCHEMAS and any(topic_matches(p, topic) for p in DERIVED_PATTERNS)


def has_wildcard(pattern: str) -> bool:
    return any(c in pattern for c in "*?[")
