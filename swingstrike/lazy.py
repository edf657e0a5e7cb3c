"""Lazy package exports (PEP 562): a package names what it offers without importing it.

A process imports only the modules it uses. Without this, ``import
swingstrike.estimation.model`` would run the package's ``__init__`` and import every
sibling, among them calibration (scipy.optimize, about 0.8 s of CPU), in every process of
the stand at once, at startup. ::

    __getattr__, __dir__ = lazy_exports(__name__, {"pseudo": ["PseudoMap", ...], ...})
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any


def lazy_exports(package: str, modules: Mapping[str, Sequence[str]]
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of ``package``: each name of ``modules[m]`` is
    imported from ``package.m`` on first use (then cached in the package's namespace)."""
    where = {name: module for module, names in modules.items() for name in names}
    if len(where) != sum(len(names) for names in modules.values()):
        raise ValueError(f"{package}: a name is exported by two modules")

    def __getattr__(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(importlib.import_module(package), name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(where)

    return __getattr__, __dir__
