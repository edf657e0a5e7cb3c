"""Typed, strict process params: each process module declares its own, this module checks them.

A process module declares what it reads from its ``params`` once, next to the code that
uses them::

    PARAMS = ParamSpec("sequencer",
        Param("rate_hz", float, 100.0, "setpoints per second (Hz)", gt=0, le=1000),
        Param("stand", str, None, "stand TOML (default: the packaged one)"),
    )

and reads them as ``params = PARAMS.check(params)``: a new dict with every declared key,
defaults filled in and each value of its declared type. The check, with its one-line
error (:class:`ParamsError`, a :class:`LaunchError`), runs

- in ``process_main``, before the node and ``setup``, in every process, on launch.toml's
  params plus its command line's ``--param`` overrides (``swingstrike run``'s ``--set``
  and ``--op``);
- at a run's start each process reports that check to the supervisor through its start
  gate (swingstrike.runtime.process.pass_start_gate) and waits: one refusal refuses the
  whole run before any process has opened the bus.

Refused: a key the process does not declare; a value of another type (an int where a
string is wanted, a bool given as any string but ``true`` / ``false``, a float that is not
finite); a number outside its range; a string outside its choices. A value of ``None``
is accepted only for a param whose default is ``None`` (it means "not set").

``python -m swingstrike.tools.params_doc`` prints every process module's params as Markdown
(docs/params.md is that output; a test keeps them the same).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from swingstrike.runtime.config import LaunchError

#: The module attribute that holds a process module's declaration.
PARAMS_ATTRIBUTE = "PARAMS"


_TYPE_NAMES = {bool: "true or false", int: "an integer", float: "a finite number",
               str: "a string", list: "a list", dict: "a table"}
_ITEM_NAMES = {bool: "booleans", int: "integers", float: "numbers", str: "strings"}


class ParamsError(LaunchError):
    """A process's params are invalid; the message (one line) names the process, the key and
    what is allowed."""


class _Refused(ValueError):
    """One value refused; the text says what is allowed (the caller adds process and key)."""


@dataclass(frozen=True)
class Param:
    """One param of a process.

    ``type``: bool, int, float, str, list or dict (a TOML table), or a tuple of those (the
    first that accepts the value wins). Numbers: ``gt`` / ``ge`` / ``lt`` / ``le`` bound
    them (floats are always finite); ``choices`` lists the allowed values (for a list: of
    its items); ``items`` is a list's item type. ``check(value)`` may convert or check the
    value further (a table through a config class) and raises ValueError / TypeError to
    refuse it. A ``default`` of None makes the param optional: None means "not set".
    """

    name: str
    type: type | tuple[type, ...]
    default: Any
    doc: str
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[Any, ...] = ()
    items: type = str
    check: Callable[[Any], Any] | None = None

    @property
    def types(self) -> tuple[type, ...]:
        return self.type if isinstance(self.type, tuple) else (self.type,)

    @property
    def optional(self) -> bool:
        return self.default is None

    def allowed(self) -> str:
        """What this param accepts, in words ("a number > 0 and <= 1000")."""
        if self.choices and list not in self.types:
            text = "one of " + ", ".join(_show(c) for c in self.choices)
        else:
            parts = []
            for t in self.types:
                if t is list:
                    parts.append(f"a list of {_ITEM_NAMES[self.items]}" + (
                        f", each one of {', '.join(_show(c) for c in self.choices)}"
                        if self.choices else ""))
                elif t is dict and hasattr(self.check, "allowed"):
                    parts.append(self.check.allowed)   # dataclass_table's description
                else:
                    parts.append(_TYPE_NAMES[t])
            text = " or ".join(parts)
            bounds = [f"{op} {_num(v)}" for op, v in
                      ((">", self.gt), (">=", self.ge), ("<", self.lt), ("<=", self.le))
                      if v is not None]
            if bounds:
                text += " " + " and ".join(bounds)
        if bool in self.types:
            text += " (or the string \"true\" / \"false\")"
        if self.optional:
            text += ", or unset"
        return text

    def convert(self, value: Any) -> Any:
        """The value as this param's type; raises _Refused saying what is allowed."""
        if value is None and self.optional:
            return None
        for t in self.types:
            ok, converted = _as_type(t, value, self.items)
            if ok:
                break
        else:
            raise _Refused(self.allowed())
        if isinstance(converted, (int, float)) and not isinstance(converted, bool):
            if not self._in_range(converted):
                raise _Refused(self.allowed())
        if self.choices:
            members = converted if isinstance(converted, list) else [converted]
            if any(m not in self.choices for m in members):
                raise _Refused(self.allowed())
        if self.check is not None:
            try:
                checked = self.check(converted)
            except (ValueError, TypeError) as exc:
                raise _Refused(f"{self.allowed()}: {exc}") from None
            if checked is not None:
                converted = checked
        return converted

    def _in_range(self, v: float) -> bool:
        return ((self.gt is None or v > self.gt) and (self.ge is None or v >= self.ge)
                and (self.lt is None or v < self.lt) and (self.le is None or v <= self.le))


def _show(value: Any) -> str:
    return f'"{value}"' if isinstance(value, str) else repr(value)


def _num(v: float) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _as_type(t: type, value: Any, items: type) -> tuple[bool, Any]:
    """(accepted, converted) for one type; the rules in the module docstring."""
    if t is bool:
        if isinstance(value, bool):
            return True, value
        if isinstance(value, str) and value.strip().lower() in ("true", "false"):
            return True, value.strip().lower() == "true"
        return False, None
    if t is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return True, value
        return False, None
    if t is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            try:
                v = float(value)
            except OverflowError:       # an int too large for a float
                return False, None
            return (True, v) if math.isfinite(v) else (False, None)
        return False, None
    if t is str:
        return (True, value) if isinstance(value, str) else (False, None)
    if t is list:
        if not isinstance(value, (list, tuple)):
            return False, None
        out = []
        for item in value:
            ok, converted = _as_type(items, item, str)
            if not ok:
                return False, None
            out.append(converted)
        return True, out
    if t is dict:
        if isinstance(value, Mapping) and all(isinstance(k, str) for k in value):
            return True, dict(value)
        return False, None
    raise TypeError(f"Param type must be bool, int, float, str, list or dict, got {t!r}")


class ParamSpec:
    """Every param of one process module, checked together (see module docstring).

    ``owner`` names the process in messages when no launch-file name is given (a process
    class built directly, in a test).
    """

    def __init__(self, owner: str, *params: Param) -> None:
        names = [p.name for p in params]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"{owner}: params declared twice: {', '.join(duplicates)}")
        self.owner = owner
        self.params: dict[str, Param] = {p.name: p for p in params}
        for p in params:   # a declaration's own default must pass its own check
            if p.default is not None:
                try:
                    p.convert(p.default)
                except _Refused as exc:
                    raise ValueError(f"{owner}: the default of {p.name} ({p.default!r}) is "
                                     f"refused by its own declaration: must be {exc}") from None

    def __iter__(self):
        return iter(self.params.values())

    def __repr__(self) -> str:
        return f"ParamSpec({self.owner!r}, {', '.join(self.params)})"

    def defaults(self) -> dict[str, Any]:
        return {p.name: _copy(p.default) for p in self}

    def check(self, values: Mapping[str, Any] | None, process: str | None = None) -> dict[str, Any]:
        """``values`` checked and completed: every declared key, of its declared type.

        Raises ParamsError ("PROCESS: bad param KEY = VALUE: must be ...", or "unknown
        param"). Idempotent: a checked dict checks to an equal one.
        """
        who = process or self.owner
        values = dict(values or {})
        unknown = sorted(set(values) - set(self.params))
        if unknown:
            known = ", ".join(sorted(self.params)) or "none"
            raise ParamsError(f"{who}: unknown param{'s' if len(unknown) > 1 else ''} "
                              f"{', '.join(unknown)} (its params: {known})")
        out = {}
        for p in self:
            if p.name not in values:
                out[p.name] = _copy(p.default)
                continue
            try:
                out[p.name] = p.convert(values[p.name])
            except _Refused as exc:
                raise ParamsError(f"{who}: bad param {p.name} = {values[p.name]!r}: "
                                  f"must be {exc}") from None
        return out

    def markdown(self, title: str) -> str:
        """A Markdown table of the params (docs/params.md)."""
        lines = [f"## `{title}`", ""]
        if not self.params:
            return "\n".join(lines + ["No params.", ""])
        lines += ["| param | default | allowed | what |", "| --- | --- | --- | --- |"]
        for p in self:
            default = "unset" if p.default is None else f"`{_toml(p.default)}`"
            lines.append(f"| `{p.name}` | {default} | {p.allowed()} | {p.doc} |")
        return "\n".join(lines + [""])


def _copy(value: Any) -> Any:
    if isinstance(value, list):
        return list(value)
    if isinstance(value, dict):
        return dict(value)
    return value


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return repr(value)


# -- tables of a config dataclass ----------------------------------------------------------
def dataclass_table(cls: type) -> Callable[[dict[str, Any]], dict[str, Any]]:
    """A ``Param.check`` for a table of ``cls``'s fields (the tracker's TrackerConfig
    overrides): unknown keys are refused, bool / int / float fields take the same values as
    params, lists become tuples, then ``cls(**table)`` runs the class's own checks."""
    annotations = {f.name: str(f.type) for f in dataclasses.fields(cls)}
    simple = {"bool": bool, "int": int, "float": float, "str": str}

    def check(table: dict[str, Any]) -> dict[str, Any]:
        unknown = sorted(set(table) - set(annotations))
        if unknown:
            raise ValueError(f"{cls.__name__} has no field{'s' if len(unknown) > 1 else ''} "
                             f"{', '.join(unknown)}")
        out = {}
        for key, value in table.items():
            t = simple.get(annotations[key])
            if t is not None:
                ok, value = _as_type(t, value, str)
                if not ok:
                    raise ValueError(f"{key} must be {_TYPE_NAMES[t]}, got {table[key]!r}")
            elif isinstance(value, list):
                value = tuple(value)
            out[key] = value
        cls(**out)
        return out

    check.allowed = f"a table of {cls.__name__} fields"  # type: ignore[attr-defined]
    return check


def field_default(cls: type, name: str) -> Any:
    """The default of dataclass ``cls``'s field ``name`` (a param that overrides it)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            if f.default is dataclasses.MISSING:
                raise ValueError(f"{cls.__name__}.{name} has no plain default")
            return f.default
    raise ValueError(f"{cls.__name__} has no field {name!r}")


# -- finding a module's declaration, overrides ---------------------------------------------
def declared_params(module: ModuleType | str) -> ParamSpec:
    """The ParamSpec of a process module (by module or dotted name; imports it).

    The module's own ``PARAMS``; else, for a module that re-uses another module's
    ``setup`` (a wrapper that patches a process for a measurement, say), the declaration
    of the module that defines that setup.
    Raises ParamsError when the module cannot be imported or none is found.
    """
    if isinstance(module, str):
        name = module
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            raise ParamsError(f"cannot import process module {module}: {exc}") from None
    else:
        mod = module
        spec = getattr(mod, "__spec__", None)   # the real name of a module run as __main__
        name = spec.name if spec is not None else mod.__name__
    declared = getattr(mod, PARAMS_ATTRIBUTE, None)
    if declared is None:
        setup_module = getattr(getattr(mod, "setup", None), "__module__", None)
        if setup_module not in (None, name, mod.__name__) and setup_module in sys.modules:
            declared = getattr(sys.modules[setup_module], PARAMS_ATTRIBUTE, None)
            name = setup_module if declared is None else name
    if not isinstance(declared, ParamSpec):
        raise ParamsError(f"process module {name} declares no params "
                          f"(a module-level {PARAMS_ATTRIBUTE} = ParamSpec(...))")
    return declared


def parse_assignment(item: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--param`` / ``--set``: VALUE as JSON, else the plain string.

    ``rate_hz=100`` gives 100, ``operation=target`` and ``operation="target"`` give
    "target", ``annotations=False`` the string "False" (which a bool param takes as false).
    """
    import json

    key, sep, value = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ParamsError(f"{item!r}: expected KEY=VALUE")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value
