"""A study's results folder: tidy Parquet tables written as tasks finish.

    OUT/study.json              the study, its plan and provenance (exokit version, hashes)
    OUT/tasks/<id>.session.parquet, OUT/tasks/<id>.trials.parquet   one pair per finished task
    OUT/failed.json             tasks that failed every attempt, with the reason
    OUT/sessions.parquet, OUT/trials.parquet   every task's rows, one table each

A task's pair is written (to a temporary name, then renamed) the moment it finishes, so a
crash loses at most the running tasks; a re-run skips every task whose pair is there with the
same manifest hash. Every column carries its unit in the field metadata where it has one, and
the tables carry the study's provenance in the schema metadata."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

UNITS = {
    "sim_time_s": "s",
    "wall_s": "s",
    "cpu_s": "s",
    "seed": "1",
    "trial": "1",
    "period": "1",
    "repeat": "1",
}


def _pa():
    from exokit.study.load import import_optional

    return import_optional("pyarrow", "export", "writing study results")


class ResultStore:
    """The results folder of one study run."""

    def __init__(
        self,
        out: Path,
        units: dict[str, str] | None = None,
        provenance: dict[str, Any] | None = None,
    ) -> None:
        self.out = Path(out)
        self.tasks = self.out / "tasks"
        self.units = {**UNITS, **(units or {})}
        self.provenance = provenance or {}

    # -- writing -------------------------------------------------------------------------
    def _table(self, rows: list[dict[str, Any]]):
        pa = _pa()
        if not rows:
            return pa.table({})
        cols: dict[str, list[Any]] = {}
        for r in rows:
            for k in r:
                cols.setdefault(k, [])
        for k in cols:
            cols[k] = [r.get(k) for r in rows]
        fields = []
        arrays = []
        for k, v in cols.items():
            # a column with no value yet (e.g. no trial labelled) keeps Arrow's null type,
            # which merges with the type other tasks give it
            arr = pa.array(v, type=pa.string()) if k == "trial_condition" else pa.array(v)
            meta = {"unit": self.units[k]} if k in self.units else None
            fields.append(pa.field(k, arr.type, metadata=meta))
            arrays.append(arr)
        meta = {"exokit.study": json.dumps(self.provenance, default=str)}
        return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))

    def _write(self, table, path: Path) -> None:
        import pyarrow.parquet as pq

        tmp = path.with_name(path.name + ".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)

    def write_task(self, task_id: str, result: dict[str, Any]) -> None:
        """Store one finished task (its trials first: the session file marks it done)."""
        self.tasks.mkdir(parents=True, exist_ok=True)
        self._write(self._table(result["trials"]), self.tasks / f"{task_id}.trials.parquet")
        self._write(self._table([result["session"]]), self.tasks / f"{task_id}.session.parquet")

    def write_meta(self, meta: dict[str, Any]) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "study.json").write_text(json.dumps(meta, indent=1, default=str))

    def write_failed(self, failed: dict[str, str], stored: list[str]) -> None:
        """Record this run's failures beside those of earlier runs into the same folder
        (a study run in ``--only`` parts keeps every part's), dropping the tasks this run
        stored after an earlier failure."""
        f = self.out / "failed.json"
        earlier = json.loads(f.read_text()) if f.exists() else {}
        merged = {k: v for k, v in earlier.items() if k not in stored} | failed
        if merged:
            f.write_text(json.dumps(merged, indent=1))
        elif f.exists():
            f.unlink()

    # -- reading -------------------------------------------------------------------------
    def done(self) -> dict[str, dict[str, Any]]:
        """Finished tasks: id -> their session row (from the per-task files)."""
        import pyarrow.parquet as pq

        out = {}
        for f in sorted(self.tasks.glob("*.session.parquet")) if self.tasks.is_dir() else []:
            try:
                rows = pq.read_table(f).to_pylist()
            except Exception:  # a torn file from a crash: the task runs again
                continue
            if rows and (self.tasks / f.name.replace(".session.", ".trials.")).exists():
                out[f.name.split(".")[0]] = rows[0]
        return out

    def consolidate(self, order: list[str]) -> tuple[int, int]:
        """Write sessions.parquet and trials.parquet from the per-task files, in plan order;
        returns their row counts."""
        import pyarrow.parquet as pq

        pa = _pa()
        counts = []
        for kind in ("session", "trials"):
            tables = []
            for tid in order:
                f = self.tasks / f"{tid}.{kind}.parquet"
                if f.exists() and (self.tasks / f"{tid}.session.parquet").exists():
                    t = pq.read_table(f)
                    if t.num_rows:
                        tables.append(t)
            name = "sessions" if kind == "session" else "trials"
            if tables:
                table = pa.concat_tables(tables, promote_options="permissive")
                table = table.replace_schema_metadata(
                    {"exokit.study": json.dumps(self.provenance, default=str)}
                )
            else:
                table = self._table([])
            self._write(table, self.out / f"{name}.parquet")
            counts.append(table.num_rows)
        return counts[0], counts[1]


def read_results(folder: Path) -> tuple[Any, Any, dict[str, Any]]:
    """A results folder's (sessions, trials) as pandas DataFrames and its study.json."""
    import pandas as pd
    import pyarrow.parquet as pq

    folder = Path(folder)
    meta = json.loads((folder / "study.json").read_text())
    out = []
    for name in ("sessions", "trials"):
        f = folder / f"{name}.parquet"
        out.append(pq.read_table(f).to_pandas() if f.exists() else pd.DataFrame())
    return out[0], out[1], meta
