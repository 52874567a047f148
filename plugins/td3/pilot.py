"""Seed 001's pilot: lambda, mu and P of eq. 8-9 by the equal-range rule, on a pilot subject.

The rule (``weights.equal_range_weights``) is fixed before any study result; its inputs are
measured here: the 24-trial Latin sweep of ``manifests/arm3_sweep_sim.yaml`` (8 gains per
joint, 25-130 N m, x 3 passes, with its MVC trials) on a person drawn for the pilot and in no
study (``population.draw(14001, "pilot")`` of the ``sim`` population, session seed 14001).
Re-run it whenever the wearer changes, before the study runs, and write its result into the
``reward`` block of the arm3 sweep and TD3 manifests:

    python -m exokit_plugins.td3.pilot [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from exokit_plugins.td3.weights import TermWeights, equal_range_weights

__all__ = ["PILOT_SEED", "SWEEP_MANIFEST", "pilot_manifest", "pilot_weights", "run_pilot"]

PILOT_SEED = 14001
SWEEP_MANIFEST = Path(__file__).resolve().parents[2] / "manifests" / "arm3_sweep_sim.yaml"


def pilot_manifest(subject: dict[str, Any], manifest: Path = SWEEP_MANIFEST) -> str:
    """The sweep manifest's text with the pilot person as the wearer and the pilot seed."""
    doc = yaml.safe_load(manifest.read_text())
    doc["sim"]["params"]["subject"] = subject
    doc["session"]["seed"] = PILOT_SEED
    return yaml.safe_dump(doc, sort_keys=False)


def pilot_weights(trials: list[dict[str, Any]]) -> TermWeights:
    """The rule's mu, lambda, P from a sweep's trial records (the learner summary's
    ``trials``): the applied gains (N m), the reach overshoot (rad) and the trial-mean EMG_n."""
    k = np.asarray([t["applied"] for t in trials], np.float64)
    e = np.asarray([t["overshoot_rad"] for t in trials], np.float64)
    m = np.asarray([t["emg_n"] for t in trials], np.float64)
    return equal_range_weights(k, e, m)


def run_pilot(registry: Any = None) -> dict[str, Any]:
    """Run the pilot sweep; its weights, spans and MVC envelopes as a plain dict."""
    from exokit.executive import CyclicExecutive
    from exokit.manifest import parse_manifest
    from exokit.registry import Registry
    from exokit.session import build_session

    reg = registry if registry is not None else Registry.discover()
    subject = reg.population("sim", path="subjects.population")().draw(PILOT_SEED, "pilot")
    text = pilot_manifest(subject)
    m, lines = parse_manifest(text, "arm3_sweep_pilot.yaml")
    session = build_session(m, reg, file="arm3_sweep_pilot.yaml", lines=lines, text=text)
    summary = CyclicExecutive(session, warn=lambda msg: None).run()
    if summary["exit"] != "completed":
        raise RuntimeError(f"pilot sweep ended {summary['exit']}: {summary.get('faults')}")
    comps = summary["components"]
    w = pilot_weights(comps["learner"]["trials"])
    return {
        "mu": w.mu,
        "lam": w.lam,
        "penalty": w.penalty,
        "overshoot_span_rad2": w.overshoot_span,
        "emg_span": w.emg_span,
        "mvc_envelope_v": {k: v["mvc"] for k, v in comps.items() if k.startswith("norm_")},
        "trials": len(comps["learner"]["trials"]),
        "seed": PILOT_SEED,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m exokit_plugins.td3.pilot", description=__doc__)
    ap.add_argument("--json", type=Path, help="also write the result to this file")
    args = ap.parse_args(argv)
    res = run_pilot()
    text = json.dumps(res, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
