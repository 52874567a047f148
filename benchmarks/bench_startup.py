"""Start-up CPU: ``exokit --help`` and a 0.01 s quickstart run, beside ``python -c pass``.

Each command runs as a fresh process; its CPU time (user + system, ``RUSAGE_CHILDREN``) is
measured. The rounds alternate the commands, and the quickstart run both with the lazy
registry (default; warm plugin index) and with every plugin imported at discovery
(``EXOKIT_LAZY_PLUGINS=0``, the previous behaviour), so the ratios are same-run. A last row
runs the quickstart without its low-pass (the PD tracks the raw sine; written to a temporary
manifest). One runs it with OpenBLAS's default idle spin (``OPENBLAS_THREAD_TIMEOUT=28``;
the CLI sets 20 unless the variable is set). Another runs the quickstart with the filter-design cache off
(``EXOKIT_FILTER_CACHE=off``): scipy.signal is imported to design the low-pass, as before the
cache. The plugin index and the design cache live in a temporary directory and are warmed by
a first run; bytecode is written (``PYTHONDONTWRITEBYTECODE`` is removed from the children's
environment), as an installed exokit has its ``.pyc`` files.

    python -m benchmarks.bench_startup [--rounds 7] [--base DIR]
        [--manifest manifests/elbow_pam_sim.yaml --duration 0.004]

``--manifest``/``--duration``: the run rows use that manifest and length instead of the
quickstart's 0.01 s (issue 18 times ``exokit run manifests/elbow_pam_sim.yaml --duration
0.004``), with a row of the same run with numba's kernels loaded (``EXOKIT_COMPILED=1``,
what a run of any length did before ``exokit.compiled``), and ``python -c "import numpy,
scipy.signal"`` (what a rig with a simulated wearer's sEMG still imports).

``--base DIR``: also run the quickstart (lazy) from another exokit tree (e.g. ``git archive
<commit> | tar -x -C DIR``), imported through a folder of links named as the packages on
``PYTHONPATH``, from ``DIR`` (its manifests), in the same rounds: a same-run before/after.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = {  # import name -> folder (pyproject's package-dir)
    "exokit": "exokit",
    "exokit_models": "models",
    "exokit_drivers": "drivers",
    "exokit_plugins": "plugins",
    "exokit_sim": "simdevices",
}
# ``python -m exokit`` runs what the ``exokit`` script runs (``exokit.cli:main``);
# ``-m exokit.cli`` would execute cli.py twice (as ``__main__`` and as ``exokit.cli``, which
# the subcommand modules import)
EXOKIT = [sys.executable, "-m", "exokit"]
RUN = [*EXOKIT, "run", "manifests/quickstart.yaml", "--duration", "0.01", "--quiet"]
COMMANDS = {
    "python -c pass": ([sys.executable, "-c", "pass"], {}),
    "exokit --help": ([*EXOKIT, "--help"], {}),
    "exokit run quickstart --duration 0.01 (lazy)": (RUN, {}),
    "same, every plugin imported (EXOKIT_LAZY_PLUGINS=0)": (RUN, {"EXOKIT_LAZY_PLUGINS": "0"}),
    # OpenBLAS's default idle spin (2^28 cycles) instead of the CLI's 2^20
    "same, OPENBLAS_THREAD_TIMEOUT=28 (OpenBLAS default)": (RUN, {"OPENBLAS_THREAD_TIMEOUT": "28"}),
    # this benchmark's command until 2026-12-20: cli.py runs twice (``__main__`` and the
    # ``exokit.cli`` its subcommand modules import); the ``exokit`` script runs it once
    # the command as written: the summary tables printed (to /dev/null), rich.table
    "same, without --quiet (summary tables printed)": (RUN[:-1], {}),
    "same, as python -m exokit.cli (cli.py executed twice)": (
        [sys.executable, "-m", "exokit.cli", *RUN[3:]],
        {},
    ),
}


def _no_filter_manifest(tmp: Path) -> Path:
    """quickstart.yaml with the ``smooth`` low-pass removed (the PD tracks the sine)."""
    import yaml

    doc = yaml.safe_load((REPO / "manifests/quickstart.yaml").read_text())
    del doc["components"]["smooth"]
    doc["components"]["ctrl"]["inputs"]["setpoint"] = "reference.angle"
    path = tmp / "quickstart_no_filter.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def cpu(cmd: list[str], env: dict[str, str], cwd: Path = REPO) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(
        cmd, check=True, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--base", type=Path, default=None, help="another exokit tree to compare")
    ap.add_argument("--manifest", default=None, help="run this manifest instead (see doc)")
    ap.add_argument("--duration", default="0.01", help="s of the runs")
    args = ap.parse_args()
    global RUN
    custom = args.manifest is not None or args.duration != "0.01"
    what = "quickstart (lazy)"
    if custom:
        name = args.manifest or "manifests/quickstart.yaml"
        what = Path(name).stem
        RUN = [*EXOKIT, "run", name, "--duration", args.duration, "--quiet"]
        for key in list(COMMANDS)[2:]:
            del COMMANDS[key]
        COMMANDS[f"exokit run {Path(name).stem} --duration {args.duration}"] = (RUN, {})
        # numba's kernels loaded whatever the length (as every run before exokit.compiled)
        COMMANDS["same, EXOKIT_COMPILED=1 (numba loaded)"] = (RUN, {"EXOKIT_COMPILED": "1"})
        # what a rig with a simulated wearer still imports for its sEMG generator
        COMMANDS["python -c 'import numpy, scipy.signal'"] = (
            [sys.executable, "-c", "import numpy, scipy.signal"],
            {},
        )
    rounds = args.rounds
    tmp = Path(tempfile.mkdtemp())
    cwd: dict[str, Path] = {}
    if args.base is not None:
        links = tmp / "base-packages"
        links.mkdir()
        for name, folder in PACKAGES.items():
            (links / name).symlink_to(args.base.resolve() / folder)
        label = f"{what} from --base {args.base}"
        # its own plugin index: the index keys entries by module mtime, so one index shared
        # by two trees would be rebuilt at every run (every plugin imported)
        base_env = {"PYTHONPATH": str(links), "EXOKIT_PLUGIN_INDEX": str(tmp / "base-index.json")}
        COMMANDS[label] = (RUN, base_env)
        cwd[label] = args.base.resolve()
    index = tmp / "plugin-index.json"
    if not custom:
        nf = [*EXOKIT, "run", str(_no_filter_manifest(tmp)), "--duration", "0.01", "--quiet"]
        COMMANDS["exokit run quickstart without its low-pass (lazy)"] = (nf, {})
        COMMANDS["same, filter-design cache off (EXOKIT_FILTER_CACHE=off)"] = (
            RUN,
            {"EXOKIT_FILTER_CACHE": "off"},
        )
    base = dict(os.environ, EXOKIT_PLUGIN_INDEX=str(index), EXOKIT_FILTER_CACHE=str(tmp / "fd"))
    base.pop("PYTHONDONTWRITEBYTECODE", None)
    cpu(RUN, base)  # builds the plugin index (a first run imports every plugin once)
    cpu(RUN, base)  # and the filter designs, and the bytecode of what a run imports
    for name, folder in cwd.items():  # the base tree's bytecode and index entries
        cpu(COMMANDS[name][0], {**base, **COMMANDS[name][1]}, folder)
        cpu(COMMANDS[name][0], {**base, **COMMANDS[name][1]}, folder)
    print(f"load average before: {os.getloadavg()}")
    times: dict[str, list[float]] = {k: [] for k in COMMANDS}
    for _ in range(rounds):
        for name, (cmd, extra) in COMMANDS.items():
            times[name].append(cpu(cmd, {**base, **extra}, cwd.get(name, REPO)))
    ref = statistics.median(times["python -c pass"])
    print(f"{'command':55s} {'median':>8s} {'range':>15s} {'x python':>9s}")
    for name, xs in times.items():
        med = statistics.median(xs)
        print(f"{name:55s} {med:7.3f}s {min(xs):6.3f}-{max(xs):6.3f}s {med / ref:8.1f}x")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
