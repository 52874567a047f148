"""What eq. 21-22's impedance law commands on the leg rig, term by term (issue 16): a recorded
``leg_sim.yaml`` session's right leg replayed through ``gait_impedance``'s own rates and law.

The session (subject, strategy, seconds; the study's offline ProMP ``seed002_leg``) runs and
is recorded; its right leg's inputs (q_d, q, the drive's q̇, the reference's rates when the
manifest binds them, the stance phase and the shoe's load) are fed tick by tick through
``JointRates`` and ``ImpedanceLaw.terms`` built from the manifest's own ``imp_right`` params
(the replay's sum is checked against the recorded command). Printed per joint, in stance and
in swing: the fraction of ticks whose command is at the drives' ±25 N m limit, the RMS of
each term (K, B and M of eq. 21, τ_c of eq. 22), of q̈_d and of the measured q̈, and q̈_d's
largest value within 90 ms after a heel strike against elsewhere.

    python -m benchmarks.leg_impedance_terms [--subject leg04] [--learner PIP-I]
        [--seconds 20] [--carries wearer] [--differenced] [--acceleration-cutoff HZ]
        [--stance-inertia false|reference|measured] [--stance-form sum|model]
        [--no-measured-acceleration]

``--carries wearer --differenced`` (the wearer-carrying eq. 22; q̇_d, q̈_d, q̇ and q̈ by
20 Hz-filtered differences of q_d and the encoder) reproduces the law before issue 16's fix,
bit for bit, for a before/after; ``--param KEY=VALUE`` sets any other ``imp_*`` param.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
import yaml

from exokit.recording.reader import open_recording

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 25.0  # N m, leg_sim.yaml's torque command bound
RATE_KEYS = ("hip_velocity", "knee_velocity", "hip_acceleration", "knee_acceleration")


def session_manifest(a: argparse.Namespace, out: Path) -> Path:
    """leg_sim.yaml for the arguments, as the seed002_leg study sets it (next to the
    manifests, so its relative paths hold)."""
    m = yaml.safe_load((ROOT / "manifests" / "leg_sim.yaml").read_text())
    m["sim"]["params"]["subject"] = a.subject
    m["session"].pop("trials", None)
    m["session"]["duration"] = a.seconds
    comps = m["components"]
    for c in ("learn_left", "learn_right"):
        comps[c]["params"]["strategy"] = a.learner
    for c in ("ref_left", "ref_right", "learn_left", "learn_right"):
        comps[c].setdefault("params", {})["model"] = a.model
    for side in ("left", "right"):
        imp, ref = comps[f"imp_{side}"], comps[f"ref_{side}"]
        imp["params"] = dict(imp.get("params", {}))
        if a.carries:
            imp["params"]["carries"] = a.carries
        if a.acceleration_cutoff:
            imp["params"]["acceleration_cutoff"] = a.acceleration_cutoff
        for kv in a.param:
            key, _, value = kv.partition("=")
            imp["params"][key] = yaml.safe_load(value)
        if a.no_measured_acceleration:
            imp["params"]["measured_acceleration"] = False
        if a.stance_form:
            imp["params"]["stance_form"] = a.stance_form
        if a.stance_inertia is not None:
            imp["params"]["stance_inertia"] = yaml.safe_load(a.stance_inertia)
        if a.differenced:
            imp["params"].pop("acceleration_cutoff", None)
            for k in ("hip_velocity", "knee_velocity", *(f"desired_{r}" for r in RATE_KEYS)):
                imp["inputs"].pop(k, None)
            for k in RATE_KEYS:
                ref.get("outputs", {}).pop(k, None)
    path = out / "leg_terms.yaml"
    path.write_text(yaml.safe_dump(m, sort_keys=False))
    return path


def replay(rec, imp: dict, rate: float) -> dict[str, np.ndarray]:
    """The right leg's per-tick terms, command, phase and rates, replayed (module doc)."""
    from exokit_plugins.gait.components import GaitImpedanceParams, JointRates, impedance_law

    p = GaitImpedanceParams(**imp.get("params", {}))
    law = impedance_law(p)
    ins = imp["inputs"]
    drive = "hip_velocity" in ins
    ref = "desired_hip_velocity" in ins
    rates = JointRates(
        rate,
        p.derivative_cutoff,
        p.acceleration_cutoff,
        drive_velocity=drive,
        reference_rates=ref,
        acceleration=True,
    )

    def series(name: str) -> dict[float, np.ndarray]:
        t, v = rec.signal(name)
        return {round(float(x), 6): np.asarray(y, float) for x, y in zip(t, v, strict=True)}

    names = {k: ins[k] for k in ins}
    sig = {k: series(v) for k, v in names.items()}
    cmd = [series("imp_right.hip"), series("imp_right.knee")]
    hs = series("right.heel_strike")
    rows: dict[str, list] = {k: [] for k in ("t", "K", "B", "M", "c", "sum", "cmd", "stance")}
    rows.update({"ddqd": [], "ddq": [], "hs": []})
    for t in sorted(cmd[0]):
        val = {k: s.get(t) for k, s in sig.items()}
        need = ["desired_hip", "desired_knee", "hip", "knee"]
        need += ["hip_velocity", "knee_velocity"] if drive else []
        need += [f"desired_{r}" for r in RATE_KEYS] if ref else []
        if any(val[k] is None for k in need):
            continue
        qd = np.array([val["desired_hip"], val["desired_knee"]], float).ravel()
        q = np.array([val["hip"], val["knee"]], float).ravel()
        dv = np.array([val["hip_velocity"], val["knee_velocity"]]).ravel() if drive else None
        rv = np.array([val[f"desired_{r}"] for r in RATE_KEYS]).ravel() if ref else None
        dqd, ddqd, dq, ddq = rates(qd, q, dv, rv)
        rows["ddq"].append(ddq)
        if not p.measured_acceleration:
            ddq = None
        st = val.get("stance")
        load = None
        if st is not None and float(st) > 0.5 and val.get("load") is not None:
            load = float(np.sum(val["load"]))
        terms = law.terms(qd, dqd, ddqd, q, dq, load, ddq)
        for k, v in terms.items():
            rows[k].append(v)
        rows["sum"].append(law.torque(qd, dqd, ddqd, q, dq, load, ddq))
        rows["cmd"].append([float(cmd[0][t]), float(cmd[1][t])])
        rows["t"].append(t)
        rows["stance"].append(load is not None)
        rows["ddqd"].append(ddqd)
        rows["hs"].append(float(hs.get(t, 0.0)) > 0.5)
    return {k: np.asarray(v) for k, v in rows.items()}


def report(r: dict[str, np.ndarray], skip: float) -> None:
    """Print the measures of the module doc from ``replay``'s rows (after ``skip`` s)."""
    keep = r["t"] >= skip
    dev = np.abs(r["sum"] - r["cmd"])[keep].max()
    print(f"replay vs recorded command: max |diff| {dev:.2e} N m over {keep.sum()} ticks")
    strikes = np.flatnonzero(r["hs"])
    near = np.zeros(len(r["t"]), bool)
    for i in strikes:
        near[i : i + 10] = True  # the strike's tick and the next nine (90 ms)
    print(
        "| joint | phase | ticks | at ±25 N m | K | B | M | τ_c | command | q̈_d | q̈ |"
        " max q̈_d after HS / elsewhere |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for j, joint in enumerate(("hip", "knee")):
        for phase, sel in (("stance", r["stance"]), ("swing", ~r["stance"])):
            s = sel & keep
            n = int(s.sum())
            if not n:
                continue

            def rms(x, s=s, j=j):
                return float(np.sqrt(np.mean(x[s, j] ** 2)))

            sat = float(np.mean(np.abs(r["cmd"][s, j]) >= LIMIT - 1e-9))
            hs_max = np.abs(r["ddqd"][s & near, j]).max() if (s & near).any() else float("nan")
            else_max = np.abs(r["ddqd"][s & ~near, j]).max()
            print(
                f"| {joint} | {phase} | {n} | {100 * sat:.0f} % | {rms(r['K']):.1f} | "
                f"{rms(r['B']):.1f} | {rms(r['M']):.1f} | {rms(r['c']):.1f} | "
                f"{rms(r['cmd']):.1f} | {rms(r['ddqd']):.1f} | {rms(r['ddq']):.1f} | "
                f"{hs_max:.0f} / {else_max:.0f} |"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subject", default="leg04")
    ap.add_argument("--learner", default="PIP-I")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--skip", type=float, default=3.0, help="s left out at the start")
    ap.add_argument("--model", default="seed002_leg")
    ap.add_argument("--carries", choices=("exo", "wearer"), default=None)
    ap.add_argument("--differenced", action="store_true")
    ap.add_argument("--acceleration-cutoff", type=float, default=None)
    ap.add_argument("--stance-inertia", default=None, help="false, reference or measured")
    ap.add_argument("--stance-form", choices=("sum", "model"), default=None)
    ap.add_argument("--no-measured-acceleration", action="store_true")
    ap.add_argument("--param", action="append", default=[], help="imp params KEY=VALUE")
    ap.add_argument("--keep", type=Path, default=None, help="also copy the recording here")
    a = ap.parse_args()
    from click.testing import CliRunner

    from exokit.cli import cli

    with tempfile.TemporaryDirectory(dir=ROOT / "manifests") as tmp:
        out = Path(tmp)
        man = session_manifest(a, out)
        rec_path = out / "leg.mcap"
        res = CliRunner().invoke(cli, ["run", str(man), "--record", str(rec_path), "--quiet"])
        if not rec_path.exists():
            raise SystemExit(f"session failed: {res.output[-2000:]}")
        rec = open_recording(rec_path)
        if a.keep:
            a.keep.write_bytes(rec_path.read_bytes())
        m = yaml.safe_load(man.read_text())
        print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        imp = m["components"]["imp_right"]["params"]
        opts = (
            f"carries {imp.get('carries', 'exo')}, "
            f"{'differenced' if a.differenced else 'rates'}, "
            f"acceleration_cutoff {imp.get('acceleration_cutoff')}, "
            f"stance_inertia {imp.get('stance_inertia', False)}, "
            f"stance_form {imp.get('stance_form', 'sum')}, "
            f"measured_acceleration {imp.get('measured_acceleration', True)}"
        )
        print(f"{a.subject} {a.learner} {a.seconds:g} s ({opts}); faults: {rec.faults()}")
        if a.param:
            print(f"imp params: {imp}")
        report(replay(rec, m["components"]["imp_right"], m["session"]["base_rate"]), a.skip)


if __name__ == "__main__":
    main()
