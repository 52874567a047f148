"""Per-step cost of seed 002's learner (issue 16): one PI^BB update per gait step.

Each measured update is ``GaitLearnerCore.end_of_step`` on one recorded-length step: E
samples at 100 Hz of hip and knee (a 1.1 s step: E = 110), K = 10 roll-outs, N = 15 basis
functions per joint, for PP-I and PIP-I (which adds eqs. 11-12 and Ψ); also the per-tick
reference evaluation (eq. 10 at one phase) that ``promp_reference`` does every 10 ms.
CPU time (``time.process_time_ns``) per call: median and p5-p95 over repeats, plus the
load average (``os.getloadavg``) before and after. Budget: one gait step (~1.1 s), and one
10 ms tick at 100 Hz: the update runs at the heel-strike tick, so it should fit inside a
tick with room to spare.

In a session (``--session S`` seconds of sim time, 100 Hz): a shoe load at the cadence
drives ``heel_strike`` -> ``promp_reference`` -> ``gait_impedance`` and ``gait_pibb``
(PIP-I, HRI connected, K roll-outs), each component's ``step`` timed in CPU per tick by a
wrapper around the bound method the executive calls: the per-tick cost of the reference and
the impedance law (swing model only; with eq. 22's wearer-carrying stance model switched on
the shoe's stance phase; and as ``leg_sim.yaml`` runs it since issue 16's fix: the exo's own
models, the reference's rates and the drive's velocity; side by side in the same session,
with a second ``promp_reference`` that also writes its rates), and the learner's step at a
heel-strike tick (buffer to arrays, eqs.
11-20, publishing ω and ω_I) apart from its ordinary ticks (one buffered row).

    python -m benchmarks.bench_gait_learner [--repeats 300] [--step 1.1] [--rollouts 10]
        [--session 120]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from exokit.executive import CyclicExecutive
from exokit.manifest import parse_manifest
from exokit.registry import Registry
from exokit.session import build_session
from exokit_plugins.gait.model_source import OPENSIM, load_promp
from exokit_plugins.gait.pibb import PIBB
from exokit_plugins.gait.strategies import GaitLearnerCore


def cpu_us(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.process_time_ns()
        fn()
        out.append((time.process_time_ns() - t0) / 1e3)
    return out


def stats(xs: list[float]) -> str:
    q = np.percentile(xs, [5, 95])
    return f"{statistics.median(xs):8.1f} | {q[0]:8.1f} - {q[1]:8.1f}"


SESSION = """
session: {{duration: {duration}}}
components:
  load: {{plugin: sine, rate: 100, outputs: {{out: load}},
          params: {{amplitude: 400, frequency: {f}, offset: 300, unit: N}}}}
  hs: {{plugin: heel_strike, rate: 100, inputs: {{in: load}}, outputs: {{out: hs, stance: stance}}}}
  ref: {{plugin: promp_reference, rate: 100, inputs: {{heel_strike: hs}},
         outputs: {{hip: qd_hip, knee: qd_knee}}}}
  ref_rates: {{plugin: promp_reference, rate: 100, inputs: {{heel_strike: hs}},
         outputs: {{hip: qr_hip, knee: qr_knee, hip_velocity: vr_hip, knee_velocity: vr_knee,
                   hip_acceleration: ar_hip, knee_acceleration: ar_knee}}}}
  vel: {{plugin: sine, rate: 100, outputs: {{out: v}},
         params: {{amplitude: 2.0, frequency: {f}, unit: rad/s}}}}
  hip: {{plugin: sine, rate: 100, outputs: {{out: q_hip}},
         params: {{amplitude: 0.3, frequency: {f}, offset: 0.1, unit: rad}}}}
  knee: {{plugin: sine, rate: 100, outputs: {{out: q_knee}},
          params: {{amplitude: 0.5, frequency: {f}, offset: 0.5, unit: rad}}}}
  hri: {{plugin: sine, rate: 100, outputs: {{out: hri}},
         params: {{amplitude: 1.5, frequency: {f}, unit: N m}}}}
  imp: {{plugin: gait_impedance, rate: 100,
         inputs: {{desired_hip: qd_hip, desired_knee: qd_knee, hip: q_hip, knee: q_knee}},
         outputs: {{hip: tau_hip, knee: tau_knee}}}}
  imp_stance: {{plugin: gait_impedance, rate: 100,
         inputs: {{desired_hip: qd_hip, desired_knee: qd_knee, hip: q_hip, knee: q_knee,
                  stance: stance, load: load}},
         outputs: {{hip: tau_hip_st, knee: tau_knee_st}},
         params: {{wearer: {{body_mass: 67.7, height: 1.77}}, carries: wearer}}}}
  imp_exo: {{plugin: gait_impedance, rate: 100,
         inputs: {{desired_hip: qr_hip, desired_knee: qr_knee, hip: q_hip, knee: q_knee,
                  stance: stance, load: load, hip_velocity: v, knee_velocity: v,
                  desired_hip_velocity: vr_hip, desired_knee_velocity: vr_knee,
                  desired_hip_acceleration: ar_hip, desired_knee_acceleration: ar_knee}},
         outputs: {{hip: tau_hip_ex, knee: tau_knee_ex}},
         params: {{wearer: {{body_mass: 67.7, height: 1.77}}, acceleration_cutoff: 40.0,
                   exo: {{reflected: 0.2025}}}}}}
  learn: {{plugin: gait_pibb, rate: 100,
           inputs: {{heel_strike: hs, hip: q_hip, knee: q_knee, hri_hip: hri, hri_knee: hri}},
           outputs: {{mismatch: mismatch}},
           params: {{target: ref, strategy: PIP-I, n_rollouts: {k}}}}}
"""


def session_costs(duration: float, step: float, rollouts: int) -> list[tuple[str, list[float]]]:
    """CPU µs per step of ref, imp and learn in a sim session (see the module docstring)."""
    text = SESSION.format(duration=duration, f=1.0 / step, k=rollouts)
    m, lines = parse_manifest(text, "bench_gait.yaml")
    s = build_session(m, Registry.discover(), file="bench_gait.yaml", lines=lines, text=text)
    names = ("ref", "ref_rates", "imp", "imp_stance", "imp_exo", "learn")
    times: dict[str, list[float]] = {n: [] for n in names}
    strikes: list[bool] = []
    for name, out in times.items():
        comp = s.components[name]
        inner = comp.step

        def timed(inner=inner, out=out, comp=comp, name=name) -> None:
            n0 = len(comp.steps) if name == "learn" else 0
            t0 = time.process_time_ns()
            inner()
            out.append((time.process_time_ns() - t0) / 1e3)
            if name == "learn":
                strikes.append(len(comp.steps) > n0)

        comp.step = timed
    summary = CyclicExecutive(s, warn=lambda msg: None).run()
    assert summary["exit"] == "completed", summary["faults"]
    hs = np.array(strikes)
    learn = np.array(times["learn"])
    return [
        ("promp_reference step (per 10 ms tick, eq. 10)", times["ref"]),
        ("promp_reference step with its q̇_d, q̈_d outputs", times["ref_rates"]),
        ("gait_impedance step (per 10 ms tick, eqs. 21-22, swing model only)", times["imp"]),
        (
            "gait_impedance step with the wearer-carrying stance model (carries: wearer)",
            times["imp_stance"],
        ),
        (
            "gait_impedance step as leg_sim.yaml (exo's models, reference and drive rates)",
            times["imp_exo"],
        ),
        ("gait_pibb step, ordinary tick (buffers one row)", learn[~hs].tolist()),
        (
            f"gait_pibb step at a heel strike (PIP-I update, K = {rollouts}; "
            f"{int(hs.sum())} updates)",
            learn[hs].tolist(),
        ),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=300)
    ap.add_argument("--step", type=float, default=1.1, help="gait step duration (s)")
    ap.add_argument("--rollouts", type=int, default=10, help="K")
    ap.add_argument("--session", type=float, default=120.0, help="sim seconds in a session")
    a = ap.parse_args()
    load0 = os.getloadavg()
    promp = load_promp(OPENSIM)
    e = round(a.step * 100)
    z = np.arange(e) / e
    rng = np.random.default_rng(0)
    wearer = promp.trajectory(z) + rng.normal(0, 0.02, (e, 2))
    tau = rng.normal(0, 1.0, (e, 2))
    rows = []
    for strategy in ("PP-I", "PIP-I"):
        core = GaitLearnerCore(promp, strategy, PIBB(n_rollouts=a.rollouts))
        core.end_of_step(z, wearer, tau)  # warm-up
        rows.append(
            (
                f"{strategy} update (E = {e}, K = {a.rollouts}, N = 15, 2 joints)",
                cpu_us(lambda c=core: c.end_of_step(z, wearer, tau), a.repeats),
            )
        )
    core = GaitLearnerCore(promp, "PIP-I")
    one = np.array([0.37])
    rows.append(
        (
            "reference q_d at one phase (per 10 ms tick)",
            cpu_us(lambda: core.reference(one), a.repeats * 10),
        )
    )
    rows += session_costs(a.session, a.step, a.rollouts)
    load1 = os.getloadavg()
    print("| what | CPU µs median | p5 - p95 |")
    print("|---|---:|---:|")
    for name, xs in rows:
        med, spread = stats(xs).split("|")
        print(f"| {name} | {med.strip()} | {spread.strip()} |")
    print(
        f"\nload average (1, 5, 15 min) before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
        f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}; {os.cpu_count()} CPUs"
    )


if __name__ == "__main__":
    main()
