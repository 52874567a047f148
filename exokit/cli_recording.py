"""The recording commands of the ``exokit`` CLI: inspect, export, repair, replay; and the
``--record`` / ``--rerun`` options of ``exokit run`` (:func:`add_recording_sinks`).

``register(cli)`` adds the commands to the click group; the recorder and Rerun sinks are
plugins (``exokit_plugins.builtin_recording``), reached by name through the registry.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import click
from rich.console import Console
from rich.markup import escape

from exokit.errors import ManifestError, RecordingError

if TYPE_CHECKING:  # the manifest model imports numpy and pydantic: not for `exokit --help`
    from rich.table import Table  # (imported where a table is drawn: not for `exokit run`)

    from exokit.manifest.model import Manifest
from exokit.richtext import console as make_console

RERUN_MODES = ("off", "spawn", "connect", "save")


def parse_rerun(mode: str) -> dict[str, Any] | None:
    """``off`` | ``spawn`` | ``connect [URL]`` | ``save FILE.rrd`` (also ``connect=URL``,
    ``save:FILE``, or just ``FILE.rrd``) -> the rerun sink's params, None for off."""
    text = mode.strip()
    if text.endswith(".rrd") and not text.startswith(("save", "connect", "spawn")):
        text = "save " + text
    head, arg = text, ""
    for sep in (" ", "=", ":"):
        if sep in text:
            h, a = text.split(sep, 1)
            if h.strip() in RERUN_MODES:
                head, arg = h.strip(), a.strip()
                break
    if head not in RERUN_MODES:
        raise ManifestError(
            f"unknown Rerun mode {mode!r}",
            path="--rerun",
            expected="off, spawn, connect [URL] or save FILE.rrd",
        )
    if head == "off":
        return None
    if head == "save":
        if not arg:
            raise ManifestError(
                "--rerun save needs a file", path="--rerun", expected="save FILE.rrd"
            )
        return {"mode": "save", "path": arg}
    if head == "connect":
        return {"mode": "connect", **({"url": arg} if arg else {})}
    if arg:
        raise ManifestError(f"--rerun spawn takes no argument, found {arg!r}", path="--rerun")
    return {"mode": "spawn"}


def _free_name(m: Manifest, base: str) -> str:
    taken = {*m.devices, *m.components, *m.sinks}
    name, i = base, 1
    while name in taken:
        name, i = f"{base}_{i}", i + 1
    return name


def add_recording_sinks(
    manifest: Manifest,
    record: str | None,
    rerun: str | None,
    *,
    metadata: dict[str, Any] | None = None,
) -> dict[str, str]:
    """Add a ``recorder`` sink writing ``record`` and a ``rerun`` sink for ``rerun`` (a mode
    string, see :func:`parse_rerun`) to ``manifest``, before it is built. Returns the
    added sinks' names -> the option that added them (for :func:`naming_options`)."""
    from exokit.manifest.model import ComponentConfig

    added: dict[str, str] = {}
    if record:
        params: dict[str, Any] = {"path": str(record)}
        if metadata:
            params["metadata"] = dict(metadata)
        name = _free_name(manifest, "recorder")
        manifest.sinks[name] = ComponentConfig(plugin="recorder", params=params)
        added[name] = "--record"
    if rerun:
        rerun_params = parse_rerun(rerun)
        if rerun_params is not None:
            name = _free_name(manifest, "rerun")
            manifest.sinks[name] = ComponentConfig(plugin="rerun", params=rerun_params)
            added[name] = "--rerun save" if rerun_params["mode"] == "save" else "--rerun"
    return added


#: A sink's hint that names a manifest key, and what to say instead for a sink an option
#: added (no flag sets ``overwrite``; ``--force`` replaces any file).
_KEY_HINT = "`overwrite: true`"
_FLAG_HINT = "choose another name, delete it, or give --force"


def option_error(exc: ManifestError, added: dict[str, str]) -> ManifestError | None:
    """``exc`` about a sink that an option added (``added``: sink -> option), restated
    about that option: no manifest file or line (the option touched none) and a hint
    with flags, not manifest keys. None if ``exc`` is about something else."""
    for name, option in added.items():
        if exc.path == f"sinks.{name}" or (exc.path or "").startswith(f"sinks.{name}."):
            hint = _FLAG_HINT if exc.hint and _KEY_HINT in exc.hint else exc.hint
            return ManifestError(
                exc.detail, path=option, expected=exc.expected, found=exc.found, hint=hint
            )
    return None


@contextlib.contextmanager
def naming_options(added: dict[str, str]) -> Iterator[None]:
    """Errors raised inside about the sinks in ``added`` name the option instead."""
    try:
        yield
    except ManifestError as exc:
        restated = option_error(exc, added)
        if restated is None:
            raise
        raise restated from None


def force_outputs(manifest: Manifest) -> None:
    """``--force``: every recorder and Rerun sink of ``manifest`` may replace any file."""
    for c in manifest.sinks.values():
        if c.plugin in ("recorder", "rerun"):
            c.params["force"] = True


def _open(path: str):
    from exokit.recording.reader import open_recording

    rec = open_recording(path)
    if rec.problems:
        err = make_console(stderr=True)
        for p in rec.problems:
            err.print(
                f"[yellow]warning:[/] {escape(path)}: {escape(p)}; read what was complete "
                f"(up to t = {rec.last_time:.3f} s); `exokit repair {escape(path)}` "
                "rewrites it with a footer",
                highlight=False,
                soft_wrap=True,
            )
    return rec


def _csv_list(values: tuple[str, ...]) -> list[str]:
    return [s.strip() for v in values for s in v.split(",") if s.strip()]


def register(cli: click.Group) -> None:
    """Add ``inspect``, ``export``, ``repair`` and ``replay`` to the ``exokit`` group."""
    from exokit.cli import (
        STDOUT,
        _guard,
        _json_default,
        _ProgressBar,
        _rerun_file,
        _summary_targets,
        check_output_file,
        err_console,
        exit_if_not_completed,
        print_failure,
        write_summaries,
    )

    @cli.command()
    @click.argument("recording", type=click.Path(dir_okay=False))
    @click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
    @_guard
    def inspect(recording: str, as_json: bool) -> None:
        """Channels, rates, durations, events, metadata and faults of RECORDING."""
        from exokit.recording.inspect import describe, render

        d = describe(_open(recording))
        if as_json:
            click.echo(json.dumps(d, indent=2, default=_json_default))
        else:
            render(d, make_console())

    @cli.command()
    @click.argument("recording", type=click.Path(dir_okay=False))
    @click.option(
        "--format",
        "fmt",
        type=click.Choice(["csv", "parquet", "asc", "blf", "candump"]),
        default=None,
        help="csv (default) or parquet; with --frames asc, blf or candump.",
    )
    @click.option("--frames", is_flag=True, help="Write the raw CAN frames as a CAN log.")
    @click.option(
        "--signals",
        multiple=True,
        metavar="A,B",
        help="Signals (names or globs) to export; default: all but exokit.*",
    )
    @click.option(
        "--output",
        "-o",
        type=click.Path(dir_okay=False),
        default=None,
        help="Output file (default: RECORDING with .csv / .parquet; - : stdout).",
    )
    @click.option(
        "--rate",
        type=float,
        default=None,
        help="Rate of the common time base (Hz); default: the fastest signal's.",
    )
    @click.option("--force", is_flag=True, help="Replace a file exokit did not write.")
    @click.pass_obj
    @_guard
    def export(
        obj: Any,
        recording: str,
        fmt: str | None,
        frames: bool,
        signals: tuple[str, ...],
        output: str | None,
        rate: float | None,
        force: bool,
    ) -> None:
        """One column per signal on a common time base (zero-order hold, see the docs);
        with --frames the raw CAN frames as an ASC, BLF or candump log."""
        from exokit.recording.canlog import FORMATS, export_frames
        from exokit.recording.export import export as do_export

        rec = _open(recording)
        if frames or fmt in FORMATS:
            if not frames or fmt not in FORMATS:
                raise ManifestError(
                    "--frames and a CAN log format go together",
                    path="--format",
                    expected="--frames --format " + "|".join(FORMATS),
                    found=f"--format {fmt}" + (" with --frames" if frames else " without --frames"),
                )
            out = output or str(Path(recording).with_suffix(FORMATS[fmt]))
            check_output_file(out, "--output", force=force)
            with _written(out, FORMATS[fmt]) as path:
                n = export_frames(rec, path, fmt)
            if not obj.quiet:
                err_console.print(
                    f"exokit: wrote {n} frames to {escape(_shown(out))}",
                    highlight=False,
                    soft_wrap=True,
                )
            return
        fmt = fmt or "csv"
        out = output or str(Path(recording).with_suffix("." + fmt))
        check_output_file(out, "--output", force=force)
        with _written(out, "." + fmt) as path:
            info = do_export(rec, path, fmt, _csv_list(signals) or None, rate)
        if not obj.quiet:
            err_console.print(
                f"exokit: wrote {info['rows']} rows x {len(info['columns'])} columns "
                f"to {escape(_shown(out))}",
                highlight=False,
                soft_wrap=True,
            )

    def _shown(out: str) -> str:
        return "stdout" if out == STDOUT else out

    @contextlib.contextmanager
    def _written(out: str, suffix: str) -> Iterator[str]:
        """The path a writer should write ``out`` to: ``out`` itself, or for ``-`` a
        temporary file copied to stdout (bytes as written: CSV, Parquet, BLF alike)
        once the writer is done (the writers want a path, and BLF and Parquet seek)."""
        if out != STDOUT:
            yield out
            return
        with tempfile.TemporaryDirectory(prefix="exokit-export-") as tmp:
            path = str(Path(tmp) / f"stdout{suffix}")
            yield path
            sys.stdout.flush()
            with open(path, "rb") as f:
                shutil.copyfileobj(f, sys.stdout.buffer)
            sys.stdout.buffer.flush()

    @cli.command()
    @click.argument("recording", type=click.Path(dir_okay=False))
    @click.option(
        "--output",
        "-o",
        type=click.Path(dir_okay=False),
        default=None,
        help="Write the repaired file here (default: in place, original as .bak).",
    )
    @click.option("--no-backup", is_flag=True, help="Do not keep the original as .bak.")
    @click.option(
        "--force",
        is_flag=True,
        help="Let --output or the .bak replace a file exokit did not write.",
    )
    @_guard
    def repair(recording: str, output: str | None, no_backup: bool, force: bool) -> None:
        """Rewrite RECORDING with a proper footer (after a crash, say)."""
        from exokit.recording.repair import repair as do_repair

        if output == STDOUT:  # the MCAP writer asks its stream for offsets: a pipe has none
            check_output_file(output, "--output", stdout_ok=False)
        r = do_repair(recording, output, backup=not no_backup, force=force)
        if r["action"] != "rewritten":
            err_console.print(
                f"exokit: {escape(recording)} is complete; nothing to repair",
                highlight=False,
                soft_wrap=True,
            )
            return
        if r["problems"]:
            err_console.print(
                f"exokit: {escape(recording)}: {escape('; '.join(r['problems']))}; rewriting it",
                highlight=False,
                soft_wrap=True,
            )
        msg = (
            f"exokit: repaired {escape(recording)}: {r['messages']} messages kept "
            f"({r['kept_bytes']} of {r['original_bytes']} bytes read), written to "
            f"{escape(r['output'])}"
        )
        if "backup" in r:
            msg += f"; the original is {escape(r['backup'])}"
        err_console.print(msg, highlight=False, soft_wrap=True)

    @cli.command()
    @click.argument("recording", type=click.Path(dir_okay=False))
    @click.option(
        "--manifest",
        type=click.Path(dir_okay=False),
        default=None,
        help="Replay through this manifest (swapped filters, controllers, learners).",
    )
    @click.option(
        "--check",
        is_flag=True,
        help="Compare every deterministic component's outputs with the recording.",
    )
    @click.option(
        "--speed",
        default="max",
        show_default=True,
        metavar="max|1|X",
        help="max: no waiting; 1: real time; X: X times real time.",
    )
    @click.option(
        "--feed",
        multiple=True,
        metavar="A,B",
        help="Components whose outputs are taken from the recording instead.",
    )
    @click.option(
        "--frames",
        "frames",
        is_flag=True,
        help="Replay recorded raw CAN frames through the real drivers.",
    )
    @click.option(
        "--against",
        type=click.Path(dir_okay=False),
        default=None,
        metavar="REC.mcap",
        help="--check: compare with this recording's signals instead (the recording an "
        "imported CAN log was made from).",
    )
    @click.option(
        "--tolerance",
        type=float,
        default=1e-9,
        show_default=True,
        help="--check: largest absolute deviation accepted.",
    )
    @click.option("--seed", type=int, default=None, help="Override the seed.")
    @click.option(
        "--record",
        type=click.Path(dir_okay=False),
        default=None,
        help="Record the replay too (an .mcap file).",
    )
    @click.option(
        "--rerun",
        "rerun_mode",
        default=None,
        metavar="MODE",
        help="Live view: off | spawn | connect [URL] | save FILE.rrd.",
    )
    @click.option(
        "--summary",
        "summary_path",
        type=click.Path(dir_okay=False),
        default=None,
        help="Write the run summary (with the check) as JSON (- : to stdout).",
    )
    @click.option(
        "--json",
        "as_json",
        is_flag=True,
        help="The run summary (with the check) as JSON on stdout (as --summary -); "
        "tables go to stderr.",
    )
    @click.option("--quiet", is_flag=True, help="No progress bar and no summary table.")
    @click.option("--force", is_flag=True, help="Let outputs replace files exokit did not write.")
    @click.pass_obj
    @_guard
    def replay(
        obj: Any,
        recording: str,
        manifest: str | None,
        check: bool,
        speed: str,
        feed: tuple[str, ...],
        frames: bool,
        against: str | None,
        tolerance: float,
        seed: int | None,
        record: str | None,
        rerun_mode: str | None,
        summary_path: str | None,
        as_json: bool,
        quiet: bool,
        force: bool,
    ) -> None:
        """Replay RECORDING's sensor data through its manifest (or --manifest)."""
        from exokit.recording.replay import parse_speed, plan_replay, run_replay
        from exokit.report import print_summary

        quiet = quiet or obj.quiet
        summary_paths = _summary_targets(summary_path, as_json)
        rate = parse_speed(speed)
        if against is not None and not check:
            raise RecordingError(
                "--against names the recording --check compares with",
                expected="--check --against REC.mcap",
                found="--against without --check",
            )
        for path, option in (
            (summary_path, "--summary"),
            (record, "--record"),
            (_rerun_file(rerun_mode), "--rerun save"),
        ):
            if path:
                check_output_file(path, option, force=force, stdout_ok=option == "--summary")
        with obj.stage("recording read"):
            rec = _open(recording)
            reference = _open(against) if against is not None else None
        if manifest is not None:
            from exokit.manifest import load_manifest

            m, lines, text = load_manifest(manifest)
            plan = plan_replay(
                rec,
                m,
                file=manifest,
                lines=lines,
                text=text,
                feed=_csv_list(feed),
                seed=seed,
                frames=frames,
            )
        else:
            plan = plan_replay(rec, feed=_csv_list(feed), seed=seed, frames=frames)
        # as ``exokit run``: a short replay runs its filters on the plain kernels
        from exokit import compiled

        try:
            compiled.check_environment()
        except ValueError as exc:
            raise click.UsageError(str(exc)) from None
        length = plan.duration if plan.duration is not None else plan.planned
        compiled.plan_session(
            min(x for x in (length, plan.data_end, rec.end_time()) if x is not None)
        )

        added: dict[str, str] = {}

        def prepare(m: Manifest) -> None:
            # the replay's data is the source's: its wearer (``plan_replay`` carries the
            # subject into the manifest) and the seed it was recorded with
            added.update(
                add_recording_sinks(
                    m,
                    record,
                    rerun_mode,
                    metadata={
                        "replay_of": str(recording),
                        "replay_manifest": manifest or "recorded",
                        "replay_of_seed": str(rec.seed),
                    },
                )
            )
            if force:
                force_outputs(m)

        # stdout carries the JSON summary alone when it is asked for there
        console = make_console(stderr=STDOUT in summary_paths)
        progress = None if quiet else _ProgressBar(console)
        registry = obj.registry()
        try:
            with obj.stage("replay ran"), naming_options(added):
                result = run_replay(
                    plan,
                    registry,
                    speed=rate,
                    check=check,
                    tolerance=tolerance,
                    prepare=prepare,
                    progress=progress,
                    handle_signals=True,
                    reference=reference,
                )
        finally:
            if progress is not None:
                progress.close()
        summary = result.summary
        if check:
            summary["check"] = {
                "against": against,
                "tolerance": tolerance,
                "passed": not result.check_failed,
                "signals": [r.__dict__ for r in result.check or []],
            }
        write_summaries(summary, summary_paths)
        if not quiet:
            print_summary(summary, console, command="replay")
        for line in replay_notes(summary):
            err_console.print(f"exokit: {escape(line)}", highlight=False, soft_wrap=True)
        if check:
            print_check(console, result.check or [], tolerance)
        print_failure(obj, result.session)
        exit_if_not_completed(summary)
        if check:
            _check_verdict(result, recording, against, tolerance)

    del inspect, export, repair, replay


def _check_verdict(result: Any, recording: str, against: str | None, tolerance: float) -> None:
    """The one-line verdict of ``replay --check``; exit 1 when something deviates, or
    when frames were replayed (or ``--against`` given) and no decoded signal could be
    compared (an imported log holds none: the reference is another recording)."""
    from exokit.cli import EXIT_FAULT, err_console

    reference = against or recording
    rows = result.check or []
    signals = [r for r in rows if not r.signal.startswith("/frames/")]
    streams = len(rows) - len(signals)
    if result.check_failed:
        bad = [r.signal for r in rows if not r.ok]
        err_console.print(
            f"[bold red]check failed:[/] {len(bad)} signal(s) deviate from "
            f"{escape(reference)}: {escape(', '.join(bad))}",
            soft_wrap=True,
        )
        sys.exit(EXIT_FAULT)
    if not signals and not (against or streams):
        return  # nothing of this kind to compare (the table said so)
    if not signals:
        hint = "" if against else " (an imported CAN log: add --against ORIGINAL.mcap)"
        err_console.print(
            f"[bold red]check failed:[/] {escape(reference)} holds none of the signals the "
            f"replay decoded, nothing was compared{escape(hint)}",
            soft_wrap=True,
        )
        sys.exit(EXIT_FAULT)
    frames = f", the frames sent match {escape(recording)}" if streams else ""
    err_console.print(
        f"check passed: {len(signals)} signal(s) match {escape(reference)}{frames} "
        f"(tolerance {tolerance:g})",
        highlight=False,
        soft_wrap=True,
    )


def replay_notes(summary: dict[str, Any]) -> list[str]:
    """What a replay says about where its data came from: the recording ended before the
    manifest's session did; ticks the recording skipped and the replay skipped too (its
    overruns are the recording's); a learner's scores are of the recorded actions."""
    r = summary.get("replay") or {}
    out = []
    if r.get("data_end_s") is not None and summary.get("exit") == "completed":
        ended = r.get("recorded_end", "completed")
        why = (
            " (the recording was cut short)"
            if not r.get("complete_recording", True)
            else f" (the recorded session ended early: {ended})"
            if ended not in (None, "completed")
            else ""
        )
        planned = r.get("planned_s")
        before = f", before the manifest's {planned:g} s session" if planned else ""
        out.append(
            f"the data ends at t = {r['data_end_s']:.3f} s{why}{before}: the replay ended with it"
        )
    if r.get("skipped_ticks"):
        n = (summary.get("timing") or {}).get("overruns")
        what = (
            f": the {n} overrun(s) reported are the recording's, reproduced, not the replay's own"
            if n
            else ""
        )
        out.append(
            f"the recording skipped {r['skipped_ticks']} ticks (overrun: skip); the "
            f"replay skipped the same ticks{what}"
        )
    for name, plugin in (r.get("learners") or {}).items():
        out.append(
            f"open-loop replay: learner {name} ({plugin}) sees the recorded session; "
            "what it publishes does not change the recorded signals (its scores are "
            "of the recorded actions)"
        )
    return out


def check_table(
    rows: list, tolerance: float, *, writer: bool = True, compact: bool = False
) -> Table:
    """The ``--check`` result: max abs deviation per signal. No cell wraps or is cut (see
    :func:`print_check`); a row's note goes under the table (:func:`check_notes`), marked
    ``*`` in the ok column. ``writer``: with the writer column; ``compact``: short, two-line
    headers."""
    from rich.table import Table

    t = Table(
        title=f"replay check (tolerance {tolerance:g})",
        caption="rec. / rep.: samples recorded / replayed" if compact else None,
    )
    t.add_column("signal", no_wrap=True)
    if writer:
        t.add_column("writer", no_wrap=True)
    heads = (
        ("rec.", "rep.", "max\n|dev|", "max\n|dt| s")
        if compact
        else ("recorded", "replayed", "max |dev|", "max |dt| s")
    )
    for col in heads:
        t.add_column(col, justify="right", no_wrap=True)
    t.add_column("ok", no_wrap=True)
    for r in rows:
        ok = "[green]ok[/]" if r.ok else "[bold red]FAIL[/]"
        if r.note:
            ok += "*"
        cells = [
            escape(r.signal),
            *([escape(r.writer)] if writer else []),
            str(r.recorded),
            str(r.replayed),
            f"{r.max_abs:.3g}",
            f"{r.max_time:.3g}",
            ok,
        ]
        t.add_row(*cells)
    return t


def check_notes(rows: list) -> list[str]:
    """One line per row with a note (``* SIGNAL: NOTE``), printed under the table."""
    return [f"* {r.signal}: {r.note}" for r in rows if r.note]


def print_check(console: Console, rows: list, tolerance: float) -> None:
    """The check table, then its notes. Signal names are never cut: if the table does not
    fit the console it drops the writer column (the JSON summary has it), then shortens
    the headers, and if it still does not fit it is printed at its full width (a terminal
    wraps the lines, a pipe keeps them) rather than squeezed."""

    def width(t: Table) -> int:
        return console.measure(t, options=console.options.update_width(1 << 16)).maximum

    table = check_table(rows, tolerance)
    out = console
    for kw in ({"writer": False}, {"writer": False, "compact": True}):
        if width(table) <= console.width:
            break
        table = check_table(rows, tolerance, **kw)
    if width(table) > console.width:
        table = check_table(rows, tolerance)
        out = Console(
            file=console.file,
            emoji=False,
            width=width(table),
            force_terminal=console.is_terminal,
            no_color=console.no_color,
            color_system=cast(Any, console.color_system),  # rich types the property wider
            highlight=False,
        )
    out.print(table)
    for line in check_notes(rows):
        console.print(escape(line), highlight=False, soft_wrap=True)


__all__ = [
    "RecordingError",
    "add_recording_sinks",
    "check_notes",
    "check_table",
    "parse_rerun",
    "print_check",
    "register",
    "replay_notes",
]
