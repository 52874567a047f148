"""Where a sim session's tick goes: CPU µs per tick of each part (issue 18's profile).

Runs a manifest through the executive with every driver's ``read``/``write``, every
component's and sink's ``step``, every twin's ``step`` and the world's wearer and physics
wrapped in a ``time.process_time_ns`` timer, and prints the mean CPU µs per tick of each
group (drivers and twins by class) and the whole loop, median over ``--rounds`` with the
load average. The wrappers add about 1 µs per call, so parts of a few µs read high.

    python -m benchmarks.tick_breakdown [--manifest leg_sim] [--seconds 5] [--rounds 3]
        [--base DIR]

With ``--base DIR`` (a source tree, e.g. from ``git archive``) every round runs the base
and this tree alternately in fresh subprocesses (each tree's packages first on
``PYTHONPATH``) and the table has both columns and their ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.tree_runs import run_in_tree
from exokit.executive import CyclicExecutive
from tests import helpers_rigs as H

_ns = time.process_time_ns


def _timed(fn: Callable[..., Any], acc: dict[str, int], key: str) -> Callable[..., Any]:
    def run(*a: Any) -> Any:
        t0 = _ns()
        try:
            return fn(*a)
        finally:
            acc[key] += _ns() - t0

    return run


def one_round(manifest: str, seconds: float) -> tuple[dict[str, float], float]:
    """(part -> CPU µs per tick, whole loop CPU µs per tick) of one run."""
    s = H.build(manifest, duration=seconds)
    acc: dict[str, int] = defaultdict(int)
    for dev in s.devices.values():
        kind = type(dev).__name__
        dev.read = _timed(dev.read, acc, f"driver read: {kind}")
        dev.write = _timed(dev.write, acc, f"driver write: {kind}")
    for comp in s.components.values():
        comp.step = _timed(comp.step, acc, f"component: {type(comp).__name__}")
    for sink in s.sinks.values():
        sink.step = _timed(sink.step, acc, "sinks")
    w = s.world
    if w is not None:
        for twin in getattr(w, "twins", {}).values():
            twin.step = _timed(twin.step, acc, f"twin: {type(twin).__name__}")
        w.step_wearer = _timed(w.step_wearer, acc, "world: wearer / walker")
        w.rig.step = _timed(w.rig.step, acc, "world: physics (forces + pymunk)")
        w.step = _timed(w.step, acc, "world (all, incl. twins)")
    ex = CyclicExecutive(s)
    t0 = _ns()
    summary = ex.run()
    loop = _ns() - t0
    assert summary["exit"] == "completed", summary["faults"]
    ticks = summary["ticks"]
    return {k: v / 1e3 / ticks for k, v in acc.items()}, loop / 1e3 / ticks


def _spawn(tree: Path | None, manifest: str, seconds: float) -> tuple[dict[str, float], float]:
    """One round in a fresh process of ``tree`` (None: this tree)."""
    res = run_in_tree(__file__, tree, ["--one", manifest, str(seconds)])
    return res["parts"], res["loop"]


def _compare(a: argparse.Namespace) -> None:
    for tree in (a.base.resolve(), None):  # warm-up: numba's caches of each tree
        _spawn(tree, a.manifest, 0.2)
    load0 = os.getloadavg()
    runs: dict[str, list[tuple[dict[str, float], float]]] = {"base": [], "this": []}
    for _ in range(a.rounds):
        runs["base"].append(_spawn(a.base.resolve(), a.manifest, a.seconds))
        runs["this"].append(_spawn(None, a.manifest, a.seconds))
    load1 = os.getloadavg()
    first = runs["base"][0][0]
    parts = sorted(
        {k for r, _ in runs["base"] + runs["this"] for k in r}, key=lambda k: -first.get(k, 0)
    )
    print(
        f"{a.manifest}: {a.seconds:g} s x {a.rounds} rounds per tree, alternating, load "
        f"{load0[0]:.2f} -> {load1[0]:.2f}; CPU µs per tick, median (min..max)\n"
    )
    print("| part | base | this | this / base |\n|---|---|---|---|")
    med = statistics.median

    def cell(xs: list[float]) -> str:
        return f"{med(xs):.1f} ({min(xs):.1f}..{max(xs):.1f})"

    rows = [
        (k, [r.get(k, 0.0) for r, _ in runs["base"]], [r.get(k, 0.0) for r, _ in runs["this"]])
        for k in parts
    ]
    rows.append(
        (
            "**whole run (incl. activation)**",
            [t for _, t in runs["base"]],
            [t for _, t in runs["this"]],
        )
    )
    for k, b, t in rows:
        ratio = f"{med(t) / med(b):.2f}" if med(b) else "—"
        print(f"| {k} | {cell(b)} | {cell(t)} | {ratio} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--manifest", default="leg_sim")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--base", type=Path, default=None, help="source tree to compare against")
    ap.add_argument("--one", nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        import exokit_drivers

        parts, loop = one_round(a.one[0], float(a.one[1]))
        print(json.dumps({"parts": parts, "loop": loop, "drivers": exokit_drivers.__file__}))
        return
    if a.base is not None:
        _compare(a)
        return
    load0 = os.getloadavg()
    rounds = [one_round(a.manifest, a.seconds) for _ in range(a.rounds)]
    load1 = os.getloadavg()
    parts = sorted({k for r, _ in rounds for k in r}, key=lambda k: -rounds[0][0].get(k, 0))
    print(
        f"{a.manifest}: {a.seconds:g} s x {a.rounds} rounds, load "
        f"{load0[0]:.2f} -> {load1[0]:.2f}; CPU µs per tick, median (min..max)\n"
    )
    print("| part | µs/tick |\n|---|---|")
    for k in parts:
        xs = [r.get(k, 0.0) for r, _ in rounds]
        print(f"| {k} | {statistics.median(xs):.1f} ({min(xs):.1f}..{max(xs):.1f}) |")
    xs = [t for _, t in rounds]
    print(
        f"| **whole run (incl. activation)** | {statistics.median(xs):.1f} "
        f"({min(xs):.1f}..{max(xs):.1f}) |"
    )


if __name__ == "__main__":
    main()
