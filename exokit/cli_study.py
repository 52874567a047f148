"""The study commands of the ``exokit`` CLI: ``exokit study STUDY.yaml`` runs a study on an
executor and ``exokit report RESULTS`` writes its statistics and figures.

``register(cli)`` adds them to the click group. Bad input (the study file, an option) exits
2 with one line before anything runs; a study with a failed task exits 1."""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path
from typing import Any

import click
import yaml
from rich.console import Console

from exokit.errors import ExokitError, ManifestError

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


def _fail(exc: BaseException, debug: bool) -> None:
    if debug:
        import traceback

        traceback.print_exception(exc)
    Console(stderr=True, highlight=False, soft_wrap=True).print(
        f"[bold red]error:[/] {exc}", markup=True
    )
    sys.exit(EXIT_BAD_INPUT)


def parse_only(values: tuple[str, ...]) -> dict[str, list[str]]:
    """``("subject=S1,S3", "setup=heavy")`` -> ``{"subject": ["S1", "S3"], ...}``."""
    out: dict[str, list[str]] = {}
    for v in values:
        name, eq, levels = v.partition("=")
        if not eq or not name.strip() or not levels.strip():
            raise ManifestError(
                f"--only {v!r}: expected FACTOR=LEVEL[,LEVEL...]",
                path="--only",
                expected="e.g. subject=S1,S3",
            )
        out.setdefault(name.strip(), []).extend(x.strip() for x in levels.split(",") if x.strip())
    return out


def parse_overrides(values: tuple[str, ...]) -> dict[str, Any]:
    """``("session.trials.count=4",)`` -> ``{"session.trials.count": 4}`` (values as YAML)."""
    out: dict[str, Any] = {}
    for v in values:
        key, eq, text = v.partition("=")
        if not eq or not key.strip():
            raise ManifestError(
                f"--override {v!r}: expected DOTTED.KEY=YAML_VALUE",
                path="--override",
                expected="e.g. session.trials.count=4",
            )
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ManifestError(
                f"--override {v!r}: the value is not YAML ({exc})".splitlines()[0],
                path="--override",
            ) from None
    return out


def register(cli: click.Group) -> None:
    """Add ``study`` and ``report`` to the ``exokit`` click group."""

    @cli.command("study")
    @click.argument("study_file", metavar="STUDY")
    @click.option(
        "--out",
        type=click.Path(file_okay=False),
        default=None,
        help="Results folder (default results/<study name>); a re-run skips the "
        "tasks stored there.",
    )
    @click.option(
        "--executor",
        type=click.Choice(["pool", "inprocess", "ray"]),
        default="pool",
        show_default=True,
    )
    @click.option(
        "--jobs",
        type=int,
        default=None,
        help="Pool workers (default: the CPU count; 1 runs in process).",
    )
    @click.option("--address", default=None, help="Ray cluster address (--executor ray).")
    @click.option(
        "--only",
        "only",
        multiple=True,
        metavar="FACTOR=LEVEL[,LEVEL]",
        help="Run only these tasks (and the sessions they need); repeatable.",
    )
    @click.option(
        "--override",
        "overrides",
        multiple=True,
        metavar="KEY=VALUE",
        help="Set a dotted manifest key in every session (YAML value), or in one "
        "with SESSION:KEY=VALUE; repeatable.",
    )
    @click.option(
        "--retries",
        type=click.IntRange(0, 10),
        default=2,
        show_default=True,
        help="Attempts after the first for a killed task or a failure that may not repeat "
        "(hardware, realtime clock); a seeded sim session's fault is not retried.",
    )
    @click.option(
        "--report/--no-report",
        "make_report",
        default=True,
        show_default=True,
        help="Write the report (exokit report) when the study is done.",
    )
    @click.option(
        "--dry-run", is_flag=True, help="Check the study and list its tasks; run nothing."
    )
    @click.option("--json", "as_json", is_flag=True, help="The closing summary as JSON (stdout).")
    @click.option("--quiet", is_flag=True, help="No progress on stderr.")
    @click.pass_context
    def study(
        ctx: click.Context,
        study_file: str,
        out: str | None,
        executor: str,
        jobs: int | None,
        address: str | None,
        only: tuple[str, ...],
        overrides: tuple[str, ...],
        retries: int,
        make_report: bool,
        dry_run: bool,
        as_json: bool,
        quiet: bool,
    ) -> None:
        """Run a study: every session of STUDY (a file, pkg:PACKAGE/PATH or a shipped name:
        seed000_pilco, seed001_td3, seed002_offline, seed002_leg, seed003_knee) on an
        executor, results as Parquet as they finish."""
        debug = getattr(ctx.obj, "debug", False)
        try:
            from exokit.study.load import load_study
            from exokit.study.plan import plan
            from exokit.study.runner import population_of, select

            ls = load_study(study_file)
            sel = parse_only(only)
            extra = parse_overrides(overrides)
            registry = ctx.obj.registry()
            population = population_of(ls, registry)
            tasks = select(plan(ls, population), sel)
            _check_sessions(ls, tasks, population, extra, registry)
            folder = Path(out) if out else Path("results") / ls.study.study.name
            if folder.exists() and not folder.is_dir():
                raise ManifestError(
                    "is a file", path="--out", expected="a folder", found=str(folder)
                )
            if dry_run:
                rows = [{**t.factors(), "task_id": t.id} for t in tasks]
                if as_json:
                    click.echo(json.dumps({"study": ls.study.study.name, "tasks": rows}, indent=1))
                else:
                    for r in rows:
                        click.echo(" ".join(f"{k}={v}" for k, v in r.items()))
                    click.echo(f"{len(rows)} tasks; nothing run")
                return
            from exokit.study.executors import make_executor

            ex = make_executor(executor, jobs, address)
        except ExokitError as exc:
            _fail(exc, debug)
            return
        from exokit.study.progress import StudyProgress, hms
        from exokit.study.runner import run_study

        prog = StudyProgress(quiet=quiet or getattr(ctx.obj, "quiet", False))
        try:
            summary = run_study(
                ls, registry, folder, ex, only=sel, extra=extra, retries=retries, events=prog
            )
        except KeyboardInterrupt as exc:
            prog.close()
            signum = signal.Signals(getattr(exc, "signum", signal.SIGINT))
            click.echo(
                f"exokit study: interrupted by {signum.name}; finished tasks are stored in "
                f"{folder} (a re-run continues)",
                err=True,
            )
            sys.exit(128 + int(signum))
        finally:
            prog.close()
        if make_report and summary["sessions_rows"]:
            from exokit.study.report import write_report

            summary["report"] = write_report(folder, registry=registry)
        if as_json:
            click.echo(json.dumps(summary, indent=1, default=str))
        else:
            con = Console(highlight=False, soft_wrap=True)
            con.print(
                f"study {summary['study']}: {summary['ran']} ran, {summary['skipped']} "
                f"stored before, {len(summary['failed'])} failed of {summary['tasks']} "
                f"tasks in {hms(summary['wall_s'])} on {summary['executor']} "
                f"({summary['slots']} slot(s)); {summary['sessions_rows']} session rows, "
                f"{summary['trial_rows']} trial rows in {folder}",
                markup=False,
            )
            for tid, why in summary["failed"].items():
                con.print(f"  failed {tid}: {why}", markup=False)
            if summary.get("report"):
                con.print(f"report: {summary['report']['html']}", markup=False)
        if summary["failed"]:
            sys.exit(EXIT_FAILED)

    @cli.command("report")
    @click.argument("results", type=click.Path(file_okay=False))
    @click.option(
        "--out",
        type=click.Path(file_okay=False),
        default=None,
        help="Where to write (default RESULTS/report).",
    )
    @click.option("--json", "as_json", is_flag=True, help="The statistics as JSON (stdout).")
    @click.pass_context
    def report(ctx: click.Context, results: str, out: str | None, as_json: bool) -> None:
        """Statistics (subject as the unit) and a self-contained HTML report of a study's
        RESULTS folder, with PNG/SVG figures and a Markdown summary."""
        debug = getattr(ctx.obj, "debug", False)
        folder = Path(results)
        if not (folder / "study.json").is_file() or not (folder / "sessions.parquet").is_file():
            _fail(
                ManifestError(
                    "not a study results folder (no study.json / sessions.parquet)",
                    file=str(folder),
                    expected="the --out folder of exokit study",
                ),
                debug,
            )
        from exokit.study.report import write_report

        try:
            written = write_report(folder, Path(out) if out else None, ctx.obj.registry())
        except ExokitError as exc:
            _fail(exc, debug)
            return
        if as_json:
            click.echo(Path(written["stats"]).read_text())
        else:
            for text in written["sections_markdown"]:
                click.echo(text)
            click.echo(
                f"wrote {written['html']}, {written['markdown']}, "
                f"{len(written['figures'])} figures (PNG + SVG)"
            )


def _check_sessions(
    ls: Any, tasks: list[Any], population: Any, extra: dict[str, Any], registry: Any
) -> None:
    """Build (not run) one session per base manifest x setup x learner x condition, so a
    bad override is bad input before anything runs (sessions that need another's exports
    are checked when they run)."""
    from exokit.manifest import parse_manifest
    from exokit.session import build_session
    from exokit.study.plan import materialize

    seen = set()
    for t in tasks:
        k = t.key
        sig = (k["session"], k["setup"], k["learner"], k["condition"])
        if sig in seen or t.needs:
            continue
        seen.add(sig)
        text, _ = materialize(ls, t, population, {}, extra)
        name = f"{ls.file} ({'/'.join(sig)})"
        m, lines = parse_manifest(text, name)
        s = build_session(m, registry, file=name, lines=lines, text=text)
        if s.world is not None:
            s.world.close()
