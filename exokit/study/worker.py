"""Run one study task (a session manifest's text) and turn its summary into tidy rows.

The same function runs in process, in a pool worker and in a Ray worker, so a study gives the
same rows on every executor. A worker keeps its plugin registry between tasks (discovered
once: the start-up cost is paid once per worker, not once per session)."""

from __future__ import annotations

import math
import os
import signal
import time
from typing import Any

_REGISTRY: Any = None


class TaskFailed(RuntimeError):
    """A session ended other than completed (its fault), or could not be built.

    ``deterministic``: running the same manifest text again gives the same failure, so the
    runner does not retry it - a manifest error, or a fault of a session on the sim clock
    with no hardware device (every random stream comes from the manifest's seed and time is
    simulated, so the session reproduces bit for bit). A fault on hardware, on a realtime
    clock or from an unavailable transport may not repeat and is retried."""

    def __init__(self, message: str, deterministic: bool = False) -> None:
        super().__init__(message)
        self.deterministic = deterministic


class TaskInterrupted(KeyboardInterrupt):
    """The operator stopped the session (SIGINT / SIGTERM): the study stops too; the task is
    neither failed nor stored, so a re-run runs it again. ``signum`` gives the exit code."""

    def __init__(self, task_id: str, signame: str) -> None:
        super().__init__(f"{task_id}: interrupted by {signame}")
        self.signum = signal.Signals[signame]


def reproduces(session: Any) -> bool:
    """Whether ``session`` replays bit for bit: simulated time, no hardware transport (its
    seed, default 0, seeds every random stream)."""
    return session.manifest.session.clock == "sim" and not session.hardware_devices


def warm() -> None:
    """Start-up work of a worker: one torch thread (so results do not depend on the core
    count), the registry discovered and the session machinery imported."""
    global _REGISTRY
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    if _REGISTRY is None:
        from exokit.registry import Registry

        _REGISTRY = Registry.discover()
    import exokit.executive
    import exokit.session  # noqa: F401


def _plain(v: Any) -> Any:
    """numpy scalars -> Python; other values unchanged."""
    if hasattr(v, "item") and not isinstance(v, (list, dict, str)):
        try:
            return v.item()
        except (ValueError, AttributeError):
            return v
    return v


def flatten(
    record: dict[str, Any], prefix: str = "", depth: int = 2, max_list: int = 16
) -> dict[str, Any]:
    """A trial record as flat columns: scalars kept, short number lists as ``name[i]``,
    mappings as ``name.key`` (``depth`` levels); long lists (traces) left out."""
    out: dict[str, Any] = {}
    for k, v in record.items():
        name = f"{prefix}{k}"
        v = _plain(v)
        if v is None or isinstance(v, (bool, int, float, str)):
            out[name] = v
        elif (
            isinstance(v, (list, tuple))
            and len(v) <= max_list
            and all(
                isinstance(_plain(x), (int, float)) and not isinstance(_plain(x), bool) for x in v
            )
        ):
            for i, x in enumerate(v):
                out[f"{name}[{i}]"] = float(_plain(x))
        elif isinstance(v, dict) and depth > 0:
            out.update(flatten(v, f"{name}.", depth - 1, max_list))
    return out


def _label(spec: dict[str, Any] | None, record: dict[str, Any], i: int) -> str | None:
    if not spec:
        return None
    if spec.get("field"):
        value = record.get(spec["field"])
        return spec["levels"].get(str(value)) if value is not None else None
    labels = spec.get("labels") or []
    return labels[i] if i < len(labels) else None


def _export(summary: dict[str, Any], spec: dict[str, Any]) -> Any:
    import numpy as np

    from exokit.study.plan import get_dotted

    value = get_dotted(summary, spec["path"])
    if spec.get("clip") is not None:
        lo, hi = spec["clip"]
        value = np.clip(np.asarray(value, float), lo, hi).tolist()
    return value


def run_task(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one task: ``{"session": row, "trials": rows, "exports": {...}}``.

    ``spec`` holds the task's id, factors, manifest text and hash, attempt, and how to read
    its trials (``trials`` path, ``trial_condition``, ``washout``) and exports. Raises
    ``TaskFailed`` when the session does not complete."""
    warm()
    from exokit.errors import ExokitError, ManifestError
    from exokit.executive import CyclicExecutive
    from exokit.manifest import parse_manifest
    from exokit.session import build_session
    from exokit.study.plan import get_dotted

    t0, c0 = time.perf_counter(), time.process_time()
    name = f"{spec['id']}.yaml"
    try:
        m, lines = parse_manifest(spec["manifest"], name)
        session = build_session(m, _REGISTRY, file=name, lines=lines, text=spec["manifest"])
    except ManifestError as exc:  # the same text fails the same way
        raise TaskFailed(f"{spec['id']}: {exc}", deterministic=True) from None
    except ExokitError as exc:
        raise TaskFailed(f"{spec['id']}: {exc}") from None
    try:
        learners = sorted(
            str(getattr(c, "plugin_name", type(c).__name__))
            for c in session.components.values()
            if getattr(c, "kind", None) == "learner"
        )
        summary = CyclicExecutive(session, warn=lambda msg: None).run()
    except ExokitError as exc:
        raise TaskFailed(f"{spec['id']}: {exc}", deterministic=reproduces(session)) from None
    if summary["exit"] == "interrupted":
        raise TaskInterrupted(spec["id"], summary.get("interrupted_by") or "SIGINT")
    if summary["exit"] != "completed":
        f = (summary.get("faults") or [{}])[0]
        raise TaskFailed(
            f"{spec['id']}: session {summary['exit']}: {f.get('source')}: {f.get('reason')}",
            deterministic=reproduces(session),
        )
    factors = spec["factors"]
    records: list[dict[str, Any]] = []
    if spec.get("trials"):
        try:
            records = list(get_dotted(summary, spec["trials"]))
        except (KeyError, IndexError, TypeError):
            raise TaskFailed(
                f"{spec['id']}: the session summary has no {spec['trials']!r} "
                "(sessions.*.trials of the study)"
            ) from None
    trials = []
    for i, rec in enumerate(records):
        row = {**factors, "task_id": spec["id"], **flatten(rec)}
        row["trial"] = int(rec.get("trial", i)) if isinstance(rec.get("trial", i), int) else i
        row["trial_condition"] = _label(spec.get("trial_condition"), rec, i)
        row["washout"] = row["trial"] < spec.get("washout", 0)
        trials.append(row)
    exports = {k: _export(summary, e) for k, e in (spec.get("export") or {}).items()}
    outcome: dict[str, Any] = {}
    for comp, s in (summary.get("components") or {}).items():
        if isinstance(s, dict) and isinstance(s.get("outcome"), dict):
            for k, v in s["outcome"].items():
                v = _plain(v)
                if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                    outcome[f"{comp}: {k}"] = float(v)
    import json

    session_row = {
        **factors,
        "task_id": spec["id"],
        "exit": summary["exit"],
        "sim_time_s": float(summary["sim_time_s"]),
        "wall_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,
        "worker_pid": os.getpid(),
        "attempt": int(spec.get("attempt", 1)),
        "manifest_sha256": spec["manifest_sha256"],
        "exokit_version": summary.get("exokit_version", ""),
        "n_trials": len(trials),
        # which learner plugin(s) ran: how a report section finds its sessions
        "learner_plugin": ",".join(learners),
        "exports_json": json.dumps(exports),
        "outcome_json": json.dumps(outcome),
    }
    return {"session": session_row, "trials": trials, "exports": exports}
