"""A module imported when one of its attributes is first used, not when it is named.

``scipy.signal`` costs ≈ 0.7-1 s CPU to import (its package ``__init__`` loads
``scipy.stats``, ``scipy.optimize`` and ``scipy.interpolate``), and modules that every
simulated session imports (the wearer's sEMG, through ``exokit_sim.worlds``) name it at
the top for functions a session may never call. ``signal = lazy_module("scipy.signal")``
keeps their code as written (``signal.butter(...)``) and moves the import to the first
call. After it, each name looked up is kept on the proxy, so a hot path pays the
indirection once per name.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

__all__ = ["LazyModule", "lazy_module"]


class LazyModule:
    """Stands in for the module ``name`` until an attribute of it is needed."""

    def __init__(self, name: str) -> None:
        self.__name = name

    @property
    def module(self) -> ModuleType:
        """The real module (imported now if it was not yet)."""
        return importlib.import_module(self.__name)

    def __getattr__(self, attr: str) -> Any:
        value = getattr(self.module, attr)
        setattr(self, attr, value)  # next time: a plain attribute, no import machinery
        return value

    def __repr__(self) -> str:
        return f"<lazy module {self.__name!r}>"


def lazy_module(name: str) -> Any:
    """A :class:`LazyModule` for ``name`` (typed ``Any``: it is used as the module)."""
    return LazyModule(name)
