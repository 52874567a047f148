"""Run a study: plan its tasks, skip those already stored, hand the rest to an executor as
their inputs are ready, store each result as it finishes, retry failed attempts, and say
what ran, what was skipped and what failed (nothing is dropped without a line about it)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from exokit import __version__
from exokit.errors import ManifestError
from exokit.study.load import LoadedStudy
from exokit.study.plan import Task, materialize, plan
from exokit.study.store import ResultStore


def population_of(ls: LoadedStudy, registry: Any) -> Any:
    """The study's subject population, from the plugin registry."""
    key = ("subjects", "population")
    from exokit.manifest.loader import line_of

    cls = registry.population(
        ls.study.subjects.population,
        path="subjects.population",
        file=ls.file,
        line=line_of(ls.lines, key),
    )
    return cls()


def select(tasks: list[Task], only: dict[str, list[str]]) -> list[Task]:
    """The tasks whose factors match every ``--only FACTOR=LEVEL,...`` (plus the sessions
    they need, so a selection always runs)."""
    if not only:
        return tasks
    known = {f: {str(t.key[f]) for t in tasks} for f in tasks[0].key} if tasks else {}
    for f, levels in only.items():
        if f not in known:
            raise ManifestError(
                f"--only {f}=...: no factor {f!r}",
                path="--only",
                expected=f"one of {', '.join(known)}",
            )
        bad = [lv for lv in levels if lv not in known[f]]
        if bad:
            raise ManifestError(
                f"--only {f}={','.join(levels)}: no {f} {', '.join(bad)} in this study",
                path="--only",
                expected=f"some of {', '.join(sorted(known[f]))}",
            )
    keep = {t.id for t in tasks if all(str(t.key[f]) in lv for f, lv in only.items())}
    by_id = {t.id: t for t in tasks}
    stack = list(keep)
    while stack:
        for dep, _ in by_id[stack.pop()].needs.values():
            if dep not in keep:
                keep.add(dep)
                stack.append(dep)
    return [t for t in tasks if t.id in keep]


def provenance(ls: LoadedStudy, executor: str) -> dict[str, Any]:
    return {
        "study": ls.study.study.name,
        "study_file": ls.file,
        "study_sha256": ls.sha256,
        "exokit_version": __version__,
        "executor": executor,
        "base_manifests": {
            n: {"path": str(b.path), "sha256": b.sha256} for n, b in ls.bases.items()
        },
    }


def _spec(ls: LoadedStudy, task: Task, text: str, digest: str, attempt: int) -> dict[str, Any]:
    s = ls.study.sessions[task.key["session"]]
    return {
        "id": task.id,
        "factors": task.factors(),
        "manifest": text,
        "manifest_sha256": digest,
        "attempt": attempt,
        "trials": s.trials,
        "trial_condition": s.trial_condition.model_dump() if s.trial_condition else None,
        "washout": ls.study.order.washout_trials,
        "export": {k: e.model_dump() for k, e in s.export.items()},
    }


def run_study(
    ls: LoadedStudy,
    registry: Any,
    out: Path,
    executor: Any,
    *,
    only: dict[str, list[str]] | None = None,
    extra: dict[str, Any] | None = None,
    retries: int = 2,
    events: Callable[..., None] | None = None,
    after_result: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run every selected task not already in ``out``; the run's summary.

    ``events(kind, **data)`` is told ``plan`` (total, skipped), ``start`` (task), ``done``
    (task, wall_s), ``retry`` / ``failed`` (task, error) and ``tick`` (running count).
    ``after_result(task_id)`` runs after each stored result (tests kill a worker there)."""
    emit = events or (lambda kind, **data: None)
    population = population_of(ls, registry)
    planned = plan(ls, population)
    tasks = select(planned, only or {})
    units = {name: m.unit for name, m in ls.study.measures.items() if m.unit}
    units.update({m.field: m.unit for m in ls.study.measures.values() if m.unit and not m.max_of})
    store = ResultStore(out, units, provenance(ls, executor.name))
    by_id = {t.id: t for t in tasks}
    prior = store.done()
    exports: dict[str, dict[str, Any]] = {
        tid: json.loads(r.get("exports_json") or "{}") for tid, r in prior.items()
    }
    texts: dict[str, tuple[str, str]] = {}
    pending: list[Task] = []
    skipped = 0
    # what is already stored is skipped if its manifest is the same (in plan order, so a
    # needed session's stored exports are known before the task that needs them)
    for t in tasks:
        if all(dep in exports for dep, _ in t.needs.values()):
            texts[t.id] = materialize(ls, t, population, exports, extra)
            if t.id in prior and prior[t.id].get("manifest_sha256") == texts[t.id][1]:
                skipped += 1
                continue
        exports.pop(t.id, None)
        pending.append(t)
    store.write_meta(
        {
            **provenance(ls, executor.name),
            "design": ls.study.design,
            "order": ls.study.order.model_dump(),
            "measures": {k: m.model_dump() for k, m in ls.study.measures.items()},
            "contrasts": [c.model_dump() for c in ls.study.contrasts],
            "curve": ls.study.curve,
            "factors_of_tasks": [{**t.factors(), "task_id": t.id} for t in tasks],
            "extra_overrides": extra or {},
            "only": only or {},
        }
    )
    emit("plan", total=len(tasks), skipped=skipped, slots=executor.slots)
    attempts: dict[str, int] = {}
    failed: dict[str, str] = {}
    running: set[str] = set()
    ran: list[str] = []
    t0 = time.perf_counter()
    try:
        while pending or running:
            for t in list(pending):
                if len(running) >= executor.slots:
                    break
                deps = [dep for dep, _ in t.needs.values()]
                if any(d in failed for d in deps):
                    pending.remove(t)
                    failed[t.id] = "a session it needs failed: " + ", ".join(
                        d for d in deps if d in failed
                    )
                    emit("failed", task=t, error=failed[t.id])
                    continue
                if not all(d in exports for d in deps):
                    continue
                if t.id not in texts:
                    texts[t.id] = materialize(ls, t, population, exports, extra)
                attempts[t.id] = attempts.get(t.id, 0) + 1
                executor.submit(_spec(ls, t, *texts[t.id], attempts[t.id]))
                pending.remove(t)
                running.add(t.id)
                emit("start", task=t)
            emit("tick", running=len(running))
            for tid, res in executor.poll(0.5):
                running.discard(tid)
                t = by_id[tid]
                if isinstance(res, BaseException):
                    msg = str(res).strip().splitlines()[0] if str(res).strip() else repr(res)
                    # a seeded sim session's fault repeats bit for bit: no retry
                    repeats = bool(getattr(res, "deterministic", False))
                    if attempts[tid] <= retries and not repeats:
                        emit("retry", task=t, error=msg)
                        pending.insert(0, t)
                    else:
                        why = (
                            "deterministic, not retried: the same manifest fails the same way"
                            if repeats and attempts[tid] <= retries
                            else f"after {attempts[tid]} attempts"
                        )
                        failed[tid] = f"{type(res).__name__}: {msg} ({why})"
                        emit("failed", task=t, error=failed[tid])
                    continue
                store.write_task(tid, res)
                exports[tid] = res["exports"]
                ran.append(tid)
                emit("done", task=t, wall_s=res["session"]["wall_s"])
                if after_result is not None:
                    after_result(tid)
    finally:
        executor.close()
        store.write_failed(failed, ran)
        # the tables hold every stored task of the study, not only this run's selection
        n_sessions, n_trials = store.consolidate([t.id for t in planned])
    return {
        "study": ls.study.study.name,
        "out": str(out),
        "executor": executor.name,
        "slots": executor.slots,
        "tasks": len(tasks),
        "skipped": skipped,
        "ran": len(ran),
        "failed": failed,
        "retried": {k: v - 1 for k, v in attempts.items() if v > 1},
        "sessions_rows": n_sessions,
        "trial_rows": n_trials,
        "wall_s": time.perf_counter() - t0,
    }
