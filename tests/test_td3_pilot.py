"""Seed 001's pilot (plugins/td3/pilot.py): the manifest it runs, the weights it derives, and
the shipped arm3 manifests carrying the weights of the last measured pilot."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from exokit.manifest import parse_manifest
from exokit_plugins.td3.pilot import PILOT_SEED, SWEEP_MANIFEST, pilot_manifest, pilot_weights
from exokit_plugins.td3.weights import equal_range_weights
from exokit_sim.population import SimPopulation

REPO = Path(__file__).resolve().parents[1]
PILOT_RESULT = REPO / "docs" / "results" / "seed001" / "pilot.json"
ARM3 = [REPO / "manifests" / "arm3_sweep_sim.yaml", REPO / "manifests" / "arm3_td3_sim.yaml"]


def test_pilot_manifest_is_the_sweep_on_the_drawn_pilot_with_the_pilot_seed() -> None:
    subject = SimPopulation().draw(PILOT_SEED, "pilot")
    text = pilot_manifest(subject)
    m, _ = parse_manifest(text, "pilot.yaml")
    assert m.session.seed == PILOT_SEED
    doc = yaml.safe_load(text)
    assert doc["sim"]["params"]["subject"] == subject
    assert subject["name"] not in SimPopulation().named()  # not a study subject
    base = yaml.safe_load(SWEEP_MANIFEST.read_text())
    # only the wearer and the seed differ from the shipped 24-trial sweep
    assert doc["components"] == base["components"] and doc["devices"] == base["devices"]
    assert doc["session"]["trials"] == base["session"]["trials"]
    p = doc["components"]["learner"]["params"]
    assert doc["session"]["trials"]["count"] == len(p["values"]) * p["passes"] == 24


def test_pilot_weights_read_the_applied_gains_reach_overshoot_and_emg() -> None:
    rng = np.random.default_rng(3)
    k = np.repeat(np.array([[25.0, 130.0, 77.5]]), 8, axis=0)
    k[::2] = k[::2, ::-1]
    e = rng.uniform(0.0, 0.2, k.shape)
    m = rng.uniform(0.1, 0.6, k.shape)
    recs = [
        {
            "applied": a.tolist(),
            "proposed": (a + 50).tolist(),
            "overshoot_rad": b.tolist(),
            "overshoot": (b * 9).tolist(),
            "emg_n": c.tolist(),
        }
        for a, b, c in zip(k, e, m, strict=True)
    ]
    w, ref = pilot_weights(recs), equal_range_weights(k, e, m)
    assert (w.mu, w.lam, w.penalty) == (ref.mu, ref.lam, ref.penalty)


def test_the_arm3_manifests_carry_the_measured_pilot_weights() -> None:
    """mu and lambda of both arm3 manifests are the stored pilot's to 4 significant figures
    (rerun ``python -m exokit_plugins.td3.pilot --json docs/results/seed001/pilot.json``
    after a wearer change), and each eq. 8 term then spans 1 over the pilot's gain range."""
    res = json.loads(PILOT_RESULT.read_text())
    assert res["seed"] == PILOT_SEED and res["trials"] == 24
    for path in ARM3:
        rw = yaml.safe_load(path.read_text())["components"]["learner"]["params"]["reward"]
        assert float(f"{res['mu']:.4g}") == rw["mu"], path
        assert float(f"{res['lam']:.4g}") == rw["lam"], path
        assert rw["penalty"] == res["penalty"], path
        assert abs(rw["mu"] * sum(res["overshoot_span_rad2"]) - 1.0) < 1e-3
        assert abs(rw["lam"] * sum(res["emg_span"]) - 1.0) < 1e-3
