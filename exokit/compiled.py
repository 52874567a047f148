"""Whether this process loads exokit's compiled (numba) kernels: a start-up cost decision.

A compiled kernel (``exokit_models.sos_kernel``, ``exokit_sim.semg_kernel``) is faster per
call than the plain-Python / numpy path it replaces, and gives the same doubles (tests), but
loading numba costs every process ≈ 0.4-0.6 s CPU even with its cache warm (numba's import
and the first dispatch, which installs its typing and lowering registries). A run too short
to win that back - ``exokit run ... --duration 0.004``, a quick check - starts faster on
the plain paths, and its samples are the same.

The choice is made when the kernels are picked (a filter's, the sEMG generator's, at
session build), never during a run, so no tick of a real-time session waits for numba:

* ``EXOKIT_COMPILED=1`` - always compiled (where numba is installed); ``0`` - never;
* unset or ``auto`` - compiled, unless the process has said its session is short:
  :func:`plan_session` (the ``exokit run`` / ``replay`` commands call it with the session's
  length) below :data:`MIN_SESSION_S`. Once numba is loaded (by anything) it is used:
  its cost is paid.

Library use (tests, benchmarks, studies building sessions in-process) plans nothing and keeps
the compiled kernels, as before.
"""

from __future__ import annotations

import math
import os
import sys

__all__ = [
    "ENV",
    "MIN_SESSION_S",
    "check_environment",
    "forbidden",
    "plan_session",
    "planned_session",
    "wanted",
]

ENV = "EXOKIT_COMPILED"

#: Sessions shorter than this (s) start on the plain kernels under ``auto``. Loading numba
#: costs ≈ 0.45 s CPU; on the elbow it saves ≈ 26 µs a 4 ms tick (its two band-passes and
#: its sEMG), so it is won back after ≈ 17,000 ticks, ≈ 70 s of session (BENCHMARKS.md,
#: session s18s). The threshold counts session time, not wall time: a replay at ``--speed
#: max`` runs the same ticks.
MIN_SESSION_S = 60.0

_planned: float | None = None


def plan_session(seconds: float | None) -> None:
    """Say how long (s) the session this process is about to build runs (None: unknown)."""
    global _planned
    _planned = None if seconds is None or not math.isfinite(seconds) else float(seconds)


def planned_session() -> float | None:
    """The length given to :func:`plan_session`, or None."""
    return _planned


def _mode() -> str:
    raw = os.environ.get(ENV, "")
    mode = raw.strip().lower()
    if mode in ("1", "on", "true", "yes"):
        return "on"
    if mode in ("0", "off", "false", "no"):
        return "off"
    if mode in ("", "auto"):
        return "auto"
    raise ValueError(f"{ENV}={raw!r}: expected 1 (always), 0 (never) or auto")


def check_environment() -> None:
    """Raise ValueError naming the variable when ``EXOKIT_COMPILED`` is not understood."""
    _mode()


def forbidden() -> bool:
    """True under ``EXOKIT_COMPILED=0``: numba is never loaded for a kernel."""
    return _mode() == "off"


def wanted() -> bool:
    """True when the compiled kernels should be loaded (see the module docstring)."""
    mode = _mode()
    if mode != "auto":
        return mode == "on"
    if "numba" in sys.modules:
        return True
    return _planned is None or _planned >= MIN_SESSION_S
