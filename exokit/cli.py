"""The ``exokit`` command line."""

from __future__ import annotations

import atexit
import contextlib
import gc
import json
import math
import os
import signal
import sys
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
from rich.console import Console
from rich.markup import escape

from exokit import __version__
from exokit.errors import ExokitError, ManifestError, PluginError
from exokit.richtext import console as make_console
from exokit.richtext import plain

if TYPE_CHECKING:  # rich.progress is imported when a bar is shown
    from rich.progress import Progress, TaskID

# OpenBLAS (numpy's and scipy's) starts its worker threads when numpy is imported, and each
# spins 2^28 cycles (≈ 0.1 s CPU here) before it sleeps, though a session may never call
# BLAS: a shorter spin (2^20 cycles, ≈ 0.4 ms) before sleeping. Numerics are unchanged;
# a value the user set is kept. Set before any exokit module imports numpy.
os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "20")

EXIT_FAULT = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130  # SIGINT; a signal ends exokit with 128 + its number (SIGTERM: 143)

err_console = make_console(stderr=True)


class Terminated(KeyboardInterrupt):
    """SIGTERM outside a session's loop: handled as Ctrl-C is (nothing contains it), with
    its own exit code."""

    signum = signal.SIGTERM


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated()


def _signal_exit(exc: BaseException) -> tuple[str, int]:
    """(signal name, exit code) of a KeyboardInterrupt / Terminated."""
    signum = signal.Signals(getattr(exc, "signum", signal.SIGINT))
    return signum.name, 128 + int(signum)


#: The file name that means "standard output" for every option that writes a file.
STDOUT = "-"


class _Context:
    """The group's options: ``--debug``, ``--plugins``, ``-v`` (``verbosity`` 1; it counts,
    so ``-vv`` is 2, for more detail later) and ``-q`` (``verbosity`` -1)."""

    def __init__(self, debug: bool, plugins: str | None, verbosity: int = 0) -> None:
        self.debug = debug
        self.only = {p.strip() for p in plugins.split(",") if p.strip()} if plugins else None
        self.verbosity = verbosity
        self._registry = None
        #: sinks the command's options added -> the option (``--record``, ``--rerun``...)
        self.option_sinks: dict[str, str] = {}

    @property
    def quiet(self) -> bool:
        return self.verbosity < 0

    def registry(self):
        from exokit.registry import Registry

        if self._registry is None:
            with self.stage("plugins loaded"):
                self._registry = Registry.discover(self.only)
        return self._registry

    @contextlib.contextmanager
    def stage(self, what: str) -> Iterator[None]:
        """With ``-v``: ``exokit: WHAT in X s`` on stderr when the block ends."""
        t0 = time.perf_counter()
        yield
        if self.verbosity > 0:
            err_console.print(
                f"exokit: {escape(what)} in {time.perf_counter() - t0:.3f} s",
                highlight=False,
                soft_wrap=True,
            )


def _fail(exc: BaseException, debug: bool) -> None:
    if debug:
        traceback.print_exception(exc)
    err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
    sys.exit(EXIT_BAD_INPUT)


def _guard(fn):
    """Bad input exits 2 with one message; --debug adds the traceback."""

    def wrapper(*args, **kwargs):
        ctx = click.get_current_context().find_object(_Context)
        try:
            return fn(*args, **kwargs)
        except KeyboardInterrupt as exc:  # outside a session's loop (it handles its own)
            name, code = _signal_exit(exc)
            when = (
                "after the session ended"
                if _PHASE["session_started"]
                else "before the session started; nothing was activated"
            )
            err_console.print(f"exokit: stopped by {name} {when}", highlight=False, soft_wrap=True)
            sys.exit(code)
        except (ManifestError, PluginError) as exc:
            _fail(exc, ctx.debug if ctx else False)
        except ExokitError as exc:
            _fail(exc, ctx.debug if ctx else False)

    wrapper.__name__ = fn.__name__
    wrapper.__doc__ = fn.__doc__
    return wrapper


class _ExokitGroup(click.Group):
    """The ``exokit`` group: its options ``--debug`` and ``--plugins A,B`` are accepted
    after the subcommand too (``exokit run M --debug``), as users type them."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        return super().parse_args(ctx, lift_group_options(args))


#: Group flags also accepted after the subcommand (``--quiet`` is each command's own).
_LIFTED_FLAGS = ("--debug", "--verbose", "-q", "-v", "-vv", "-vvv")


def lift_group_options(args: list[str]) -> list[str]:
    """Move ``--debug``, ``-v``/``--verbose``, ``-q`` and ``--plugins X`` (or
    ``--plugins=X``) found after the subcommand to the front, where click expects the
    group's options; nothing after ``--``."""
    end = args.index("--") if "--" in args else len(args)
    front: list[str] = []
    rest: list[str] = []
    i = 0
    while i < end:
        a = args[i]
        if a in _LIFTED_FLAGS or a.startswith("--plugins="):
            front.append(a)
        elif a == "--plugins" and i + 1 < end:
            front += [a, args[i + 1]]
            i += 1
        else:
            rest.append(a)
        i += 1
    return [*front, *rest, *args[end:]]


@click.group(cls=_ExokitGroup)
@click.version_option(__version__, prog_name="exokit")
@click.option(
    "--debug",
    is_flag=True,
    help="Show tracebacks for errors, and the failing component's traceback after a fault.",
)
@click.option(
    "--plugins",
    "plugins",
    default=None,
    metavar="A,B",
    help="Load only these plugin entry points (also: EXOKIT_PLUGINS).",
)
@click.option(
    "-v",
    "--verbose",
    count=True,
    help="Say how long each stage took (plugins loaded, manifest read, session built, "
    "session ran, summary written).",
)
@click.option(
    "-q",
    "quiet",
    is_flag=True,
    help="No progress and no tables on the terminal (as each command's --quiet).",
)
@click.pass_context
def cli(ctx: click.Context, debug: bool, plugins: str | None, verbose: int, quiet: bool) -> None:
    """Run, simulate, record and learn assistive-exoskeleton sessions.

    Shell completion: eval "$(_EXOKIT_COMPLETE=bash_source exokit)" in ~/.bashrc
    (zsh_source, fish_source for those shells)."""
    if quiet and verbose:
        raise click.UsageError("-q and -v contradict each other; give one")
    ctx.obj = _Context(debug, plugins, -1 if quiet else verbose)
    _PHASE["session_started"] = False


def _load(
    ctx: _Context,
    manifest: str,
    record: str | None = None,
    rerun: str | None = None,
    force: bool = False,
    runs: bool = True,
    **overrides: Any,
):
    """Read and build MANIFEST's session. ``runs``: whether it will run (``validate`` only
    builds it): with the session's length, this tells the filters whether loading the
    compiled kernels is worth it (``exokit.compiled``; the samples are the same)."""
    from exokit import compiled
    from exokit.cli_recording import add_recording_sinks, force_outputs, naming_options
    from exokit.manifest import load_manifest
    from exokit.session import build_session

    with ctx.stage("manifest read"):
        m, lines, text = load_manifest(manifest)
    try:
        compiled.check_environment()
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None
    length = overrides.get("duration")
    compiled.plan_session((m.session.length() if length is None else length) if runs else 0.0)
    reg = ctx.registry()
    added = add_recording_sinks(m, record, rerun)
    ctx.option_sinks.update(added)
    if force:
        force_outputs(m)
    with ctx.stage("session built"), naming_options(added):
        return build_session(m, reg, file=manifest, lines=lines, text=text, **overrides)


class _RunCommand(click.Command):
    """``exokit run``: also takes ``--rerun save FILE.rrd`` / ``--rerun connect URL`` as two
    words, the way the issue and the docs write them (click options take one value)."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        return super().parse_args(ctx, join_rerun_words(args))


def join_rerun_words(args: list[str]) -> list[str]:
    """``[..., "--rerun", "save", "F.rrd", ...]`` -> ``[..., "--rerun", "save F.rrd", ...]``
    (likewise ``connect`` followed by a URL); anything else is left as it is."""
    out = list(args)
    i = 0
    while i + 2 < len(out):
        if (
            out[i] == "--rerun"
            and not out[i + 2].startswith("-")
            and (out[i + 1] == "save" or (out[i + 1] == "connect" and "://" in out[i + 2]))
        ):
            out[i + 1 : i + 3] = [f"{out[i + 1]} {out[i + 2]}"]
        i += 1
    return out


@cli.command(cls=_RunCommand)
@click.argument("manifest", type=click.Path(dir_okay=True))
@click.option(
    "--duration",
    type=float,
    default=None,
    help="Override the session length (s); a trial protocol is cut at it.",
)
@click.option("--clock", type=click.Choice(["sim", "realtime", "hardware"]), default=None)
@click.option("--seed", type=int, default=None)
@click.option(
    "--summary",
    "summary_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write the run summary as JSON (- : to stdout).",
)
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help="The run summary as JSON on stdout (as --summary -); the table goes to stderr.",
)
@click.option(
    "--quiet",
    is_flag=True,
    help="No progress bar and no summary table (stderr "
    "keeps the one line saying the session is live, and errors).",
)
@click.option(
    "--record",
    type=click.Path(dir_okay=False),
    default=None,
    help="Record the session to this .mcap file.",
)
@click.option(
    "--rerun",
    "rerun",
    default=None,
    metavar="MODE",
    help="Live view: off | spawn | connect [URL] | save FILE.rrd (default: off).",
)
@click.option(
    "--force",
    is_flag=True,
    help="Let outputs (--record, --summary, .rrd, the "
    "manifest's recorders) replace files exokit did not write.",
)
@click.pass_obj
@_guard
def run(
    obj: _Context,
    manifest: str,
    duration: float | None,
    clock: str | None,
    seed: int | None,
    summary_path: str | None,
    as_json: bool,
    quiet: bool,
    record: str | None,
    rerun: str | None,
    force: bool,
) -> None:
    """Run the session described by MANIFEST."""
    from exokit.executive import CyclicExecutive, make_clock

    quiet = quiet or obj.quiet
    summary_paths = _summary_targets(summary_path, as_json)
    if duration is not None and duration <= 0:
        raise ManifestError(
            "--duration must be positive",
            path="--duration",
            expected="a duration > 0 s",
            found=repr(duration),
        )
    for path, option in (
        (summary_path, "--summary"),
        (record, "--record"),
        (_rerun_file(rerun), "--rerun save"),
    ):
        if path:
            check_output_file(path, option, force=force, stdout_ok=option == "--summary")
    session = _load(obj, manifest, record, rerun, force, duration=duration, seed=seed)
    # stdout carries the JSON summary alone when it is asked for there
    console = make_console(stderr=STDOUT in summary_paths)
    progress = None if quiet else _ProgressBar(console)
    ex_clock = make_clock(session, clock)

    def started() -> None:
        _PHASE["session_started"] = True
        err_console.print(
            f"exokit: running {escape(repr(session.manifest.session.name))} for "
            f"{session.duration():g} s on the "
            f"{type(ex_clock).__name__.removesuffix('Clock').lower()} clock "
            "(Ctrl-C stops safely)",
            highlight=False,
            soft_wrap=True,
        )

    def abandoned(summary: dict[str, Any] | None, code: int) -> None:
        """The stop watchdog ended the session (a component did not return)."""
        if summary is not None:
            write_summaries(summary, summary_paths)
        reason = summary["faults"][0]["reason"] if summary else "the session did not end"
        err_console.print(
            f"exokit: {escape(reason)} (exit {code})", highlight=False, soft_wrap=True
        )

    ex = CyclicExecutive(
        session,
        ex_clock,
        progress=progress,
        handle_signals=True,
        on_start=started,
        on_abandon=abandoned,
    )
    from exokit.cli_recording import naming_options

    # sinks are configured when the session starts: their errors name the option too
    with obj.stage("session ran"), naming_options(obj.option_sinks):
        summary = ex.run()
    if progress is not None:
        progress.close()
    with obj.stage("summary written"):
        write_summaries(summary, summary_paths)
    if not quiet:
        from exokit.report import print_summary  # (rich.table: not for a --quiet run)

        print_summary(summary, console)
    print_failure(obj, session)
    exit_if_not_completed(summary, "; actuators were driven to their safe values")


def _summary_targets(summary_path: str | None, as_json: bool) -> list[str]:
    """Where the summary goes: the ``--summary`` file (``-``: stdout), and stdout for
    ``--json`` (once, if both say stdout)."""
    out = [summary_path] if summary_path else []
    if as_json and STDOUT not in out:
        out.append(STDOUT)
    return out


def write_summaries(summary: dict[str, Any], paths: list[str]) -> None:
    """The summary as JSON to each of ``paths`` (``-``: stdout)."""
    for p in paths:
        if p == STDOUT:
            click.echo(summary_json(summary))
        else:
            Path(p).write_text(summary_json(summary))


def print_failure(obj: _Context, session: Any) -> None:
    """``--debug`` after a fault: the traceback of the exception that ended the session
    (the summary and the fault line keep only its message)."""
    exc = getattr(session, "failure", None)
    if obj.debug and exc is not None:
        err_console.print(
            "exokit --debug: the traceback of the fault:", highlight=False, soft_wrap=True
        )
        traceback.print_exception(exc, file=sys.stderr)


def exit_if_not_completed(summary: dict[str, Any], after_fault: str = "") -> None:
    """A fault: its first cause on stderr, exit 1; an interrupted session: exit 130."""
    if summary["exit"] == "fault":
        f = summary["faults"][0]
        err_console.print(
            f"[bold red]fault:[/] {escape(f['source'])}: {escape(f['reason'])} "
            f"(t = {f['time_s']:.3f} s){after_fault}",
            highlight=False,
            soft_wrap=True,
        )
        sys.exit(EXIT_FAULT)
    if summary["exit"] == "interrupted":
        name = summary.get("interrupted_by") or "SIGINT"
        sys.exit(128 + int(getattr(signal.Signals, name, signal.SIGINT)))


def _rerun_file(mode: str | None) -> str | None:
    from exokit.cli_recording import parse_rerun

    params = parse_rerun(mode) if mode else None
    return params.get("path") if params else None


#: What each output option writes, and whether it replaces an earlier exokit file of its
#: kind (a summary does; a recording or an .rrd only with the sink's ``overwrite: true``).
OUTPUT_KINDS = {
    "--summary": ("summary", True),
    "--record": ("recording", False),
    "--rerun save": ("rrd", False),
    "--output": ("export", True),
}


def check_output_file(
    path: str,
    option: str,
    *,
    force: bool = False,
    stdout_ok: bool = True,
    kind: tuple[str, bool] | None = None,
) -> None:
    """Before a session runs: the file an option names may be replaced
    (``exokit.outputs``: never a file exokit did not write, unless ``--force``) and can be
    created, tried by creating it (and removing it again), not by asking ``os.access``
    (which says yes to root for a path no one can create): a long session's output is not
    lost at the end. ``-`` is stdout (where ``stdout_ok``). ``kind``: (output kind,
    replaces its own kind) where ``OUTPUT_KINDS[option]`` does not say."""
    from exokit.outputs import check_overwrite

    if path == STDOUT:
        if not stdout_ok:
            raise ManifestError(
                "this output cannot go to stdout",
                path=option,
                expected="a file name",
                found="-",
            )
        return
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ManifestError(
            "cannot write a file here: it is a folder",
            path=option,
            found=path,
            expected="a file name",
        )
    if not folder.exists():
        raise ManifestError(
            "cannot write a file here: its folder does not exist",
            path=option,
            found=path,
            expected=f"a file in an existing folder ({folder})",
        )
    if not folder.is_dir():
        raise ManifestError(
            f"cannot write a file here: {folder} is a file, not a folder",
            path=option,
            found=path,
            expected="a file in a folder",
        )
    what, replace_own = kind or OUTPUT_KINDS[option]
    check_overwrite(p, what, where=option, force=force, replace_own=replace_own)
    try_create(p, option)


def try_create(path: Path, option: str) -> None:
    """Open ``path`` for writing without changing it: an existing file is opened (not
    truncated), a new one is created and removed again. ``ManifestError`` naming
    ``option`` with the system's reason if that fails."""
    existed = path.exists()
    flags = os.O_WRONLY | (0 if existed else os.O_CREAT | os.O_EXCL)
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as exc:
        raise ManifestError(
            f"cannot {'write' if existed else 'create'} the file: {exc.strerror}",
            path=option,
            found=str(path),
        ) from None
    os.close(fd)
    if not existed:
        with contextlib.suppress(OSError):
            path.unlink()


def summary_json(summary: dict[str, Any]) -> str:
    """The run summary as strict JSON: NaN and infinities (a mean of nothing) become null."""
    return json.dumps(_finite(summary), indent=2, default=_json_default, allow_nan=False)


def _finite(o: Any) -> Any:
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_finite(v) for v in o]
    return o


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return _finite(o.item())
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    return str(o)


class _ProgressBar:
    """A rich progress bar that appears only once a run has taken more than a second."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self.t0 = time.perf_counter()
        self.bar: Progress | None = None
        self.task: TaskID | None = None

    def __call__(self, now: float, total: float) -> None:
        if self.bar is None:
            if time.perf_counter() - self.t0 < 1.0 or not total:
                return
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn("session time"),
                BarColumn(),
                TextColumn("{task.completed:.1f}/{task.total:.1f} s"),
                TimeRemainingColumn(),
                console=self.console,
                transient=True,
            )
            self.bar.start()
            self.task = self.bar.add_task("run", total=total)
        if self.task is not None:
            self.bar.update(self.task, completed=now)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


@cli.command()
@click.argument("manifest", type=click.Path(dir_okay=True))
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help="What the manifest builds (signals, devices, components, sinks) as JSON on stdout; "
    "bad input still exits 2 with the error on stderr.",
)
@click.pass_obj
@_guard
def validate(obj: _Context, manifest: str, as_json: bool) -> None:
    """Check MANIFEST and print its schedule table."""
    from exokit.report import rates_table, schedule_table

    session = _load(obj, manifest, runs=False)
    if session.world is not None:  # built to check the twins' configuration; not run
        session.world.close()
    if as_json:
        click.echo(json.dumps(validation_record(manifest, session), indent=2))
        return
    if obj.quiet:
        return
    console = make_console()
    console.print(rates_table(session))
    console.print(schedule_table(session))
    counts = ", ".join(
        _count(len(getattr(session, what)), what[:-1])
        for what in ("signals", "devices", "components", "sinks")
    )
    console.print(
        f"[green]ok[/]: {escape(str(manifest))} is valid ({counts})",
        highlight=False,
        soft_wrap=True,
    )
    if session.hardware_devices:
        console.print(
            "note: no hardware bus was opened ("
            + ", ".join(session.hardware_devices)
            + "); whether the rig answers is checked when the session runs",
            highlight=False,
            soft_wrap=True,
        )


def validation_record(manifest: str, session: Any) -> dict[str, Any]:
    """``exokit validate --json``: what a valid manifest builds."""
    m = session.manifest
    return {
        "manifest": str(manifest),
        "valid": True,
        "session": m.session.name,
        "base_rate_hz": session.base_rate,
        "duration_s": session.duration(),
        "seed": session.seed,
        "signals": [
            {
                "name": name,
                "unit": sig.spec.unit,
                "shape": list(sig.spec.shape),
                "rate_hz": sig.spec.sample_rate,
                "writer": sig.spec.writer,
            }
            for name, sig in session.signals.items()
        ],
        "devices": [
            {"name": name, "driver": d.driver, "rate_hz": float(d.rate)}
            for name, d in m.devices.items()
        ],
        "components": [
            {
                "name": name,
                "plugin": m.components[name].plugin,
                "rate_hz": float(m.components[name].rate or session.base_rate),
            }
            for name in session.components
            if name in m.components
        ],
        "sinks": [{"name": name, "plugin": m.sinks[name].plugin} for name in session.sinks],
        "hardware_devices": list(session.hardware_devices),
    }


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


@cli.command()
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@click.pass_obj
@_guard
def plugins(obj: _Context, as_json: bool) -> None:
    """List every installed plugin: name, kind, distribution, version."""
    from rich.table import Table

    reg = obj.registry()
    rows = reg.all_plugins()
    if as_json:
        click.echo(
            json.dumps(
                {
                    "plugins": [
                        {
                            "name": r.name,
                            "kind": r.kind,
                            "entry_point": r.entry_point,
                            "distribution": r.distribution,
                            "version": r.version,
                        }
                        for r in rows
                    ],
                    "broken": [b.__dict__ for b in reg.broken],
                },
                indent=2,
            )
        )
        return
    t = Table(title="exokit plugins")
    for col in ("name", "kind", "entry point", "distribution", "version"):
        t.add_column(col)
    for r in rows:
        t.add_row(*map(plain, (r.name, r.kind, r.entry_point, r.distribution, r.version)))
    console = make_console()
    console.print(t)
    for b in reg.broken:
        err_console.print(
            f"[red]failed to load plugin {escape(repr(b.entry_point))}[/] "
            f"(distribution {escape(b.distribution)}): {escape(str(b.error))}",
            highlight=False,
            soft_wrap=True,
        )
    if reg.skipped:
        console.print(
            f"not loaded (restricted): {escape(', '.join(reg.skipped))}",
            highlight=False,
            soft_wrap=True,
        )


@cli.command()
def schema() -> None:
    """Print the JSON Schema of a manifest (for editor completion)."""
    from exokit.manifest.model import json_schema

    click.echo(json.dumps(json_schema(), indent=2))


@cli.group()
def bench() -> None:
    """Measure this computer."""


@bench.command("loop")
@click.option("--rate", type=float, default=1000.0, show_default=True, help="Loop rate (Hz).")
@click.option("--seconds", type=float, default=10.0, show_default=True)
@click.option(
    "--manifest",
    type=click.Path(),
    default=None,
    help="Pipeline to run (default: the built-in quickstart pipeline).",
)
@click.option("--json", "as_json", is_flag=True)
@click.pass_obj
@_guard
def bench_loop(
    obj: _Context, rate: float, seconds: float, manifest: str | None, as_json: bool
) -> None:
    """How well this computer holds RATE: exokit's executive beside a bare loop."""
    from exokit.benchloop import render, run_bench

    def on_round(i: int, n: int) -> None:
        if not as_json:
            err_console.print(
                f"exokit: bench loop round {i + 1}/{n} (bare loop, then exokit)",
                highlight=False,
                soft_wrap=True,
            )

    result = run_bench(rate, seconds, manifest, obj.registry(), on_round)
    if as_json:
        click.echo(json.dumps(result, indent=2))
    else:
        make_console().print(render(result))


from exokit.cli_recording import register as _register_recording  # noqa: E402

_register_recording(cli)

from exokit.cli_study import register as _register_study  # noqa: E402

_register_study(cli)


from exokit.cli_probe import register as _register_probe  # noqa: E402

_register_probe(cli)

from exokit.cli_canlog import register as _register_canlog  # noqa: E402

_register_canlog(cli)


#: What the command line has done so far (for the message of a signal outside the loop).
_PHASE = {"session_started": False}


def _teardown_without_rescanning() -> None:
    """At exit: collect the garbage once, then freeze what is still alive.

    Python's own teardown collects cycles again after it has cleared every module, walking
    the whole heap of numpy, pydantic and the plugins (≈ 0.1 s CPU of a 0.5 s quickstart).
    The collection here runs the finalizers of whatever is garbage at exit, as Python's
    first collection at exit would; only objects still alive then (module globals) are left
    to plain reference counting, and Python never promised ``__del__`` for those."""
    gc.collect()
    gc.freeze()


def main() -> None:
    # SIGTERM while plugins load or a session is built: one message and exit 143 (not death
    # by signal, -15, with nothing said); a session's loop installs its own handlers
    signal.signal(signal.SIGTERM, _raise_terminated)
    # registered first, so it runs after the atexit handlers of whatever the command loads
    atexit.register(_teardown_without_rescanning)
    cli(prog_name="exokit")


if __name__ == "__main__":
    main()
