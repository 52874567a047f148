"""Replay speed (issue 5): a 60 s recording of the bench_recorder session, ``--speed max``.

Records the 35-signal 1 kHz session once, then measures (rounds alternate):

* **read**: opening the recording and decoding every signal (what any replay starts with);
* **replay, recorded pipeline**: the 5 plants replaced by replay devices, the 30 filters and
  controllers re-run live (``exokit replay REC``); the live sim run of the same session is
  timed in the same round for comparison (its plants are cheap models, so replay cannot
  gain much there; on a sim rig the twins and physics would be what the replay saves);
* **replay, study pipeline**: a swapped manifest with one envelope filter per plant output
  at 50 Hz (``exokit replay REC --manifest M``; the recorded 1 kHz samples arrive in blocks
  of 20): how fast recorded sensor data goes through a pipeline under study.

and the issue's target, the seed 000 elbow session (``manifests/elbow_pam_sim.yaml``: 250 Hz
devices and control, 1 kHz physics inside the world), recorded for ``--seconds``:

* **elbow, signal replay** (``exokit replay REC``): the world and the twins are gone, the 5
  drivers are replay devices, the 9 filters and controllers and the outcome sink run live;
* **elbow, frame replay** (``exokit replay REC --frames``): the real drivers decode the
  recorded CAN frames again;
* **elbow, signal replay, tick by tick**: as the signal replay, with the filters fed tick by
  tick (``run_replay(blocks=False)``, every replay before session s18s) instead of filtering
  the whole recording ahead (``exokit.recording.replay_blocks``): the same samples.

Real-time factor = session seconds / wall seconds (read + build + run). Goal: >= 100x.
CPU time (the process's) is quoted beside wall time: the machine is shared.

    python -m benchmarks.bench_replay [--seconds 60] [--rounds 5] [--only elbow]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from benchmarks.bench_recorder import CHAINS, registry, run, session_text, spread
from exokit.cli_recording import add_recording_sinks
from exokit.executive import CyclicExecutive
from exokit.manifest import load_manifest, parse_manifest
from exokit.recording.reader import open_recording
from exokit.recording.replay import plan_replay, run_replay
from exokit.session import build_session

ELBOW = Path(__file__).resolve().parents[1] / "manifests" / "elbow_pam_sim.yaml"


def record_elbow(path: Path, seconds: float, reg) -> None:
    """``exokit run manifests/elbow_pam_sim.yaml --duration S --record PATH``."""
    m, lines, text = load_manifest(str(ELBOW))
    add_recording_sinks(m, str(path), None)
    s = build_session(m, reg, file=str(ELBOW), lines=lines, text=text, duration=seconds)
    summary = CyclicExecutive(s).run()
    assert summary["exit"] == "completed", summary["faults"]


def swap_text(seconds: float, rate: float = 50.0) -> str:
    """A study pipeline: an envelope of each recorded plant output, at ``rate`` (Hz),
    fed by the recording in blocks of 1000 / rate samples."""
    comps = "\n".join(
        f"  env{i}: {{plugin: envelope, rate: {rate:g}, inputs: {{in: p{i}.y}}, "
        f"outputs: {{out: e{i}}}, params: {{cutoff: 2}}}}"
        for i in range(CHAINS)
    )
    return f"session: {{name: swap, duration: {seconds}}}\ncomponents:\n{comps}\n"


def replay_once(
    path: Path, reg, manifest: str | None = None, frames: bool = False, blocks: bool = True
) -> tuple[float, float, float]:
    """(wall s, CPU s of read + build + run, session s)."""
    t0, c0 = time.perf_counter(), time.process_time()
    rec = open_recording(path)
    if manifest is None:
        plan = plan_replay(rec, frames=frames)
    else:
        m, lines = parse_manifest(manifest, "<swap>")
        plan = plan_replay(rec, m, file="<swap>", lines=lines, text=manifest)
    res = run_replay(plan, reg, speed=None, **({} if blocks else {"blocks": False}))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert res.summary["exit"] == "completed", res.summary["faults"]
    return wall, cpu, res.summary["sim_time_s"]


def report(rows: dict[str, list[tuple[float, float]]], seconds: float) -> None:
    print("| what | wall s, median (min – max) | CPU s, median | real-time factor, wall (CPU) |")
    print("|---|---|---|---|")
    for name, xs in rows.items():
        walls, cpus = [x[0] for x in xs], [x[1] for x in xs]
        print(
            f"| {name} | {spread(walls)} | {statistics.median(cpus):.3f} | "
            f"{seconds / statistics.median(walls):.0f}x "
            f"({seconds / statistics.median(cpus):.0f}x) |"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--only", choices=["elbow", "bench"], default=None)
    a = ap.parse_args()
    reg = registry()
    with tempfile.TemporaryDirectory() as tmp:
        if a.only != "elbow":
            path = Path(tmp) / "bench.mcap"
            run(
                session_text(a.seconds, f"  rec: {{plugin: recorder, params: {{path: '{path}'}}}}"),
                reg,
            )
            size = path.stat().st_size
            rows: dict[str, list[tuple[float, float]]] = {
                "live sim run": [],
                "read + decode": [],
                "replay, recorded pipeline": [],
                "replay, study pipeline (50 Hz)": [],
            }
            for _ in range(a.rounds):
                rows["live sim run"].append(run(session_text(a.seconds), reg)[:2])
                t0, c0 = time.perf_counter(), time.process_time()
                rec = open_recording(path)
                n = sum(len(rec.signal(s)[0]) for s in rec.signals)
                rows["read + decode"].append((time.perf_counter() - t0, time.process_time() - c0))
                rows["replay, recorded pipeline"].append(replay_once(path, reg)[:2])
                rows["replay, study pipeline (50 Hz)"].append(
                    replay_once(path, reg, swap_text(a.seconds))[:2]
                )
            print(
                f"{a.seconds:g} s recording of {CHAINS} loops at 1 kHz ({size / 1e6:.1f} MB, "
                f"{n:,} samples), --speed max, {a.rounds} alternating rounds\n"
            )
            report(rows, a.seconds)
            print()
        if a.only != "bench":
            path = Path(tmp) / "elbow.mcap"
            record_elbow(path, a.seconds, reg)
            rec = open_recording(path)
            rows = {
                "elbow, signal replay": [],
                "elbow, signal replay, tick by tick": [],
                "elbow, frame replay (--frames)": [],
            }
            for _ in range(a.rounds):
                rows["elbow, signal replay"].append(replay_once(path, reg)[:2])
                rows["elbow, signal replay, tick by tick"].append(
                    replay_once(path, reg, blocks=False)[:2]
                )
                rows["elbow, frame replay (--frames)"].append(
                    replay_once(path, reg, frames=True)[:2]
                )
            print(
                f"{a.seconds:g} s recording of {ELBOW.name} ({path.stat().st_size / 1e6:.1f} "
                f"MB, {len(rec.signals)} signals, {len(rec.frames)} frame channels), "
                f"--speed max, {a.rounds} alternating rounds\n"
            )
            report(rows, a.seconds)
    print("\ngoal: >= 100x real time")


if __name__ == "__main__":
    main()
