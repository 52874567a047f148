"""Studies: the study manifest (one-line errors naming file, key, line), the plan (seeds from
factors, counterbalanced orders), the executors (same rows in process, on the pool and on
Ray; a killed worker loses nothing; a failing task is reported, never dropped, and retried
only if it may not repeat - a seeded sim session's fault repeats; a re-run skips what is
stored) and the Parquet tables."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest
from click.testing import CliRunner

from exokit.cli import cli
from exokit.errors import ManifestError
from exokit.registry import Registry
from exokit.study.executors import InProcessExecutor, PoolExecutor
from exokit.study.load import load_study, resolve_resource
from exokit.study.plan import (
    condition_orders,
    factor_seed,
    get_dotted,
    materialize,
    plan,
    set_dotted,
    williams_square,
)
from exokit.study.runner import population_of, run_study
from exokit.study.store import ResultStore, read_results
from exokit.study.worker import TaskFailed, reproduces

pytest.importorskip("pyarrow")
pytest.importorskip("pandas")

ELBOW = "pkg:exokit_plugins/manifests/elbow_pam_sim.yaml"
#: what differs between executors and attempts by nature (time, process), not results; the
#: components' outcome tables hold their own compute timings (PILCO's GP fit seconds)
VOLATILE = {"wall_s", "cpu_s", "worker_pid", "attempt", "outcome_json"}


def tiny_study(
    tmp_path: Path, name: str = "tiny", subjects: str = "[S1, S2]", extra: str = ""
) -> Path:
    """2 subjects x assisted / unassisted, two 1.5 s trials a session (a few s each)."""
    f = tmp_path / f"{name}.yaml"
    f.write_text(f"""
study: {{name: {name}, seed: 3}}
sessions:
  elbow:
    manifest: {ELBOW}
    overrides: {{session.trials: {{count: 2, duration: 1.5, rest: 0.5}}}}
    trials: components.outcome.trials
subjects: {{names: {subjects}}}
conditions:
  assisted: {{components.assist.params.gain: 40.0}}
  unassisted: {{components.assist.params.gain: 0.0}}
order: {{scheme: abba}}
repeats: 1
measures:
  biceps: {{field: biceps mean activation, unit: "1"}}
  error: {{field: elbow tracking RMS error (rad), unit: rad}}
contrasts: [{{factor: condition, levels: [unassisted, assisted]}}]
curve: biceps mean activation
{extra}""")
    return f


@pytest.fixture(scope="module")
def registry():
    return Registry.discover()


def _rows(folder: Path):
    s, t, _ = read_results(folder)
    s = s.drop(columns=[c for c in VOLATILE if c in s]).sort_values("task_id")
    t = t.sort_values(["task_id", "trial"])
    return s.reset_index(drop=True), t.reset_index(drop=True)


# -- the study manifest --------------------------------------------------------------------
def _bad(tmp_path: Path, text: str) -> str:
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    r = CliRunner().invoke(cli, ["study", str(f), "--out", str(tmp_path / "out"), "--quiet"])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, r.output
    assert not (tmp_path / "out").exists()
    return lines[0]


GOOD = f"""study: {{name: s, seed: 0}}
sessions:
  elbow: {{manifest: {ELBOW}}}
subjects: {{names: [S1]}}
"""


@pytest.mark.parametrize(
    "text, says",
    [
        (GOOD + "desing: within\n", "unknown key 'desing'"),
        (GOOD.replace("[S1]", "[S1, S9]"), "unknown subject(s) 'S9'"),
        (GOOD.replace("names: [S1]", "names: [S1], draw: 3"), "either names"),
        (GOOD.replace(ELBOW, "nope.yaml"), "no such file"),
        (GOOD.replace(ELBOW, "pkg:exokit_plugins/manifests/nope.yaml"), "no installed package"),
        (GOOD + "setups: {heavy: {sim.params.load_mass: lots}}\n", "load_mass"),
        (GOOD + "setups: {x: {'devices.encoder[3].rate': 1}}\n", "does not fit"),
        (GOOD + "order: {scheme: zigzag}\n", "order.scheme"),
        (
            GOOD.replace("{manifest: " + ELBOW + "}", "{manifest: " + ELBOW + ", needs: {k: b.x}}"),
            "names no other session",
        ),
        # no experiment reads a hidden parameter: the population hands out none
        (
            GOOD.replace("{names: [S1]}", "{names: [S1], calibration: {x: mvc_envelope_V}}"),
            "unknown key 'calibration'",
        ),
        (
            GOOD + "setups: {x: {components.norm.params.mvc: '${subject.mvc_envelope_V}'}}\n",
            "unknown placeholder",
        ),
    ],
)
def test_bad_study_is_one_line_naming_the_key(tmp_path, text, says):
    line = _bad(tmp_path, text)
    assert says in line, line


def test_error_names_file_and_line(tmp_path):
    line = _bad(tmp_path, GOOD + "\n\nrepeats: 0\n")
    assert "bad.yaml:7: repeats" in line and "greater than or equal to 1" in line


def test_packaged_manifests_resolve_by_package_name():
    p = resolve_resource("pkg:exokit_plugins/manifests/elbow_pilco_sim.yaml")
    assert p.is_file() and p.name == "elbow_pilco_sim.yaml"
    ls = load_study("seed000_pilco")  # a shipped study by its short name
    assert ls.bases["pilco"].path.name == "elbow_pilco_sim.yaml"
    with pytest.raises(ManifestError, match="shipped study name"):
        load_study("seed999")


# -- the plan ------------------------------------------------------------------------------
def test_seeds_come_from_factors_not_positions(tmp_path, registry):
    full = load_study(tiny_study(tmp_path, "a", "[S1, S2, S3]"))
    one = load_study(tiny_study(tmp_path, "b", "[S3]"))
    pop = population_of(full, registry)
    s3 = {t.id: t.seed for t in plan(full, pop) if t.key["subject"] == "S3"}
    assert s3 == {t.id: t.seed for t in plan(one, pop)}
    seeds = [t.seed for t in plan(full, pop)]
    assert len(set(seeds)) == len(seeds)  # every session its own seed
    key = plan(full, pop)[0].key
    assert factor_seed(3, key) == plan(full, pop)[0].seed != factor_seed(4, key)


def test_drawn_subjects_are_one_person_each_and_stable(tmp_path, registry):
    text = tiny_study(tmp_path, "d5", "[]").read_text().replace("names: []", "draw: 5")
    (tmp_path / "d5.yaml").write_text(text)
    (tmp_path / "d3.yaml").write_text(text.replace("draw: 5", "draw: 3"))
    ls5, ls3 = load_study(tmp_path / "d5.yaml"), load_study(tmp_path / "d3.yaml")
    pop = population_of(ls5, registry)
    t5, t3 = plan(ls5, pop), plan(ls3, pop)
    by5 = {t.key["subject"]: t.subject_spec for t in t5}
    assert list(by5) == ["P001", "P002", "P003", "P004", "P005"]
    assert {t.key["subject"]: t.subject_spec for t in t3} == {
        k: by5[k] for k in ("P001", "P002", "P003")
    }
    assert by5["P001"] != by5["P002"]
    # every session of a drawn subject gets the same person, through sim.params.subject
    texts = {materialize(ls5, t, pop)[0] for t in t5 if t.key["subject"] == "P002"}
    import yaml

    people = {json.dumps(yaml.safe_load(x)["sim"]["params"]["subject"]) for x in texts}
    assert len(texts) == 4 and len(people) == 1  # ABBA: four sessions, one person


def test_population_sets_the_wearer_and_nothing_hidden(tmp_path, registry):
    """The sim population reaches a session only through sim.params.subject: the MVC
    envelope is the session's own MVC calibration step, not the subject's emg_rms_mvc."""
    ls = load_study(tiny_study(tmp_path))
    pop = population_of(ls, registry)
    assert not hasattr(pop, "calibration")
    assert pop.overrides("S2") == {"sim.params.subject": "S2"}
    import yaml

    base = yaml.safe_load(ls.bases["elbow"].text)
    d = yaml.safe_load(materialize(ls, plan(ls, pop)[0], pop)[0])
    d["sim"]["params"]["subject"] = base["sim"]["params"]["subject"]
    d["session"]["seed"] = base["session"]["seed"]
    # only the study's own overrides differ from the base manifest
    d["session"]["trials"] = base["session"]["trials"]
    d["components"]["assist"]["params"]["gain"] = base["components"]["assist"]["params"]["gain"]
    assert d == json.loads(json.dumps(base))


def test_orders_abba_and_balanced_latin_square():
    abba = condition_orders(["A", "B"], "abba", 3)
    assert abba == [["A", "B", "B", "A"], ["B", "A", "A", "B"], ["A", "B", "B", "A"]]
    for k in (2, 3, 4, 5):
        rows = williams_square(k)
        assert all(sorted(r) == list(range(k)) for r in rows)  # each once per row
        for pos in range(k):  # each condition equally often at each position
            counts = [sum(r[pos] == c for r in rows) for c in range(k)]
            assert len(set(counts)) == 1
        pairs = [(r[i], r[i + 1]) for r in rows for i in range(k - 1)]
        counts = {p: pairs.count(p) for p in set(pairs)}
        assert len(counts) == k * (k - 1) and len(set(counts.values())) == 1  # carry-over
    assert (
        condition_orders(["A", "B", "C"], "latin", 7)[6]
        == condition_orders(["A", "B", "C"], "latin", 7)[0]
    )


def test_overrides_and_yaml_anchors(tmp_path, registry):
    doc = {"a": {"b": [{"c": 1}, {"c": 2}]}}
    set_dotted(doc, "a.b[-1].c", 5)
    set_dotted(doc, "a.new.deep", 1)
    assert get_dotted(doc, "a.b[1].c") == 5 and doc["a"]["new"] == {"deep": 1}
    with pytest.raises(KeyError):
        set_dotted(doc, "a.b[7].c", 1)
    # the base manifest shares its task by a YAML anchor: a setup edits one use only
    f = tiny_study(tmp_path, extra="setups: {big: {sim.params.task.peak: 2.8}}\n")
    ls = load_study(f)
    pop = population_of(ls, registry)
    import yaml

    d = yaml.safe_load(materialize(ls, plan(ls, pop)[0], pop)[0])
    assert d["sim"]["params"]["task"]["peak"] == 2.8
    assert d["components"]["reference"]["params"]["params"]["peak"] == 2.5
    assert d["session"]["seed"] == plan(ls, pop)[0].seed


# -- running -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def inprocess_run(tmp_path_factory, registry):
    tmp = tmp_path_factory.mktemp("study")
    ls = load_study(tiny_study(tmp))
    out = tmp / "inprocess"
    summary = run_study(ls, registry, out, InProcessExecutor())
    return ls, out, summary


def test_in_process_run_writes_tidy_parquet(inprocess_run):
    import pyarrow.parquet as pq

    ls, out, summary = inprocess_run
    assert summary["ran"] == 8 and not summary["failed"]  # 2 subjects x ABBA
    s, t, _ = read_results(out)
    assert len(s) == 8 and len(t) == 16
    for col in (
        "subject",
        "setup",
        "learner",
        "condition",
        "repeat",
        "period",
        "sequence",
        "seed",
        "trial",
        "trial_condition",
        "washout",
    ):
        assert col in t, col
    assert set(s["manifest_sha256"].str.len()) == {64}
    schema = pq.read_schema(out / "trials.parquet")
    assert schema.field("elbow tracking RMS error (rad)").metadata[b"unit"] == b"rad"
    prov = json.loads(schema.metadata[b"exokit.study"])
    assert prov["base_manifests"]["elbow"]["sha256"] == ls.bases["elbow"].sha256
    assert prov["exokit_version"] and prov["study_sha256"] == ls.sha256
    # the subject's order: S1 A-B-B-A (assisted first), S2 B-A-A-B
    s1 = s[s.subject == "S1"].sort_values("period")
    assert list(s1.condition) == ["assisted", "unassisted", "unassisted", "assisted"]
    assert list(s1.repeat) == [0, 0, 1, 1]
    # assistance lowers the biceps activation the rig measures, in every session pair
    m = t.groupby(["subject", "condition"])["biceps mean activation"].mean().unstack()
    assert (m["assisted"] < m["unassisted"]).all()
    # one file pair per task, written as it finished
    assert len(list((out / "tasks").glob("*.session.parquet"))) == 8


def test_rerun_skips_what_is_stored(inprocess_run, registry, tmp_path):
    import shutil

    ls, ref, _ = inprocess_run
    out = tmp_path / "copy"
    shutil.copytree(ref, out)
    summary = run_study(ls, registry, out, InProcessExecutor())
    assert summary["ran"] == 0 and summary["skipped"] == 8
    # a changed manifest (here: an override) is a different task result: it runs again
    summary = run_study(
        ls,
        registry,
        out,
        InProcessExecutor(),
        only={"subject": ["S2"]},
        extra={"components.assist.params.deadband": 0.03},
    )
    assert summary["ran"] == 4 and summary["skipped"] == 0
    assert summary["sessions_rows"] == 8  # the tables keep S1's stored sessions


def test_pool_gives_the_same_rows_and_survives_a_killed_worker(inprocess_run, registry, tmp_path):
    ls, ref, _ = inprocess_run
    out = tmp_path / "pool"
    ex = PoolExecutor(2)
    killed = []

    def kill_one(task_id: str) -> None:
        pids = ex.worker_pids()
        if not killed and pids:  # mid-study: a result stored, others running
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    summary = run_study(ls, registry, out, ex, after_result=kill_one)
    assert killed and not summary["failed"] and summary["ran"] == 8
    assert summary["retried"], "the killed worker's task was not retried"
    s0, t0 = _rows(ref)
    s1, t1 = _rows(out)
    assert s1.equals(s0) and t1.equals(t0)
    assert read_results(out)[0]["worker_pid"].nunique() >= 2


def test_ray_gives_the_same_rows(inprocess_run, registry, tmp_path):
    ray = pytest.importorskip("ray")
    from exokit.study.executors import RayExecutor

    ls, ref, _ = inprocess_run
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        summary = run_study(ls, registry, tmp_path / "ray", RayExecutor())
    finally:
        ray.shutdown()
    assert summary["ran"] == 8 and not summary["failed"] and summary["executor"] == "ray"
    s0, t0 = _rows(ref)
    s1, t1 = _rows(tmp_path / "ray")
    assert s1.equals(s0) and t1.equals(t0)


def _ray_task_workers() -> list[int]:
    """Pids of Ray worker processes running a study task: Ray titles a worker by the
    function it runs (``ray::run_task``; an idle one is ``ray::IDLE``)."""
    import psutil

    pids = []
    for p in psutil.process_iter(["pid", "cmdline"]):
        cmd = " ".join(p.info["cmdline"] or [])
        if cmd.startswith("ray::run_task"):
            pids.append(p.info["pid"])
    return pids


def _busy_task_worker(stop, window: float = 0.2) -> int | None:
    """A Ray worker titled ``ray::run_task`` that is computing (its CPU time grows over
    ``window`` s): the title outlives its task by a moment, and an idle worker's does not
    grow. None once ``stop`` is set."""
    import time

    import psutil

    while not stop.is_set():
        for pid in _ray_task_workers():
            try:
                p = psutil.Process(pid)
                c0 = sum(p.cpu_times()[:2])
                time.sleep(window)
                if sum(p.cpu_times()[:2]) - c0 > 0.02 * window and pid in _ray_task_workers():
                    return pid
            except psutil.NoSuchProcess:
                continue
        time.sleep(0.02)
    return None


def test_ray_survives_a_killed_worker_mid_study(inprocess_run, registry, tmp_path):
    """A local Ray instance (ray.init(num_cpus=2)); after the first stored result a worker
    busy with another task is SIGKILLed: that task comes back as lost and is retried, the
    study completes every task, the tasks stored before the kill are not run again (their
    files untouched) and the tables equal the in-process run's.

    The kill is made from a thread, so the study's driver goes on submitting tasks while a
    busy worker is looked for (waiting inside ``after_result`` would hold the next task
    back). On a busy machine the kill can still land just as a task returns; then nothing
    is lost and nothing retried, and the scenario is run again (up to three times) rather
    than asserting on a race."""
    ray = pytest.importorskip("ray")
    pytest.importorskip("psutil")
    import threading

    from exokit.study.executors import RayExecutor

    ls, ref, _ = inprocess_run

    def attempt(out: Path) -> tuple[dict, list[int], dict[str, bytes]]:
        killed: list[int] = []
        before: dict[str, bytes] = {}
        stop = threading.Event()
        hunters: list[threading.Thread] = []

        def hunt() -> None:
            pid = _busy_task_worker(stop)
            if pid is None:
                return
            for f in sorted((out / "tasks").glob("*.parquet")):
                before[f.name] = f.read_bytes()
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

        def kill_one(task_id: str) -> None:
            if not hunters:
                hunters.append(threading.Thread(target=hunt, daemon=True))
                hunters[0].start()

        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        try:
            summary = run_study(ls, registry, out, RayExecutor(), after_result=kill_one)
        finally:
            stop.set()
            for h in hunters:
                h.join(timeout=30)
            ray.shutdown()
        return summary, killed, before

    for n in range(3):
        out = tmp_path / f"ray_kill{n}"
        summary, killed, before = attempt(out)
        assert not summary["failed"] and summary["ran"] == 8
        if killed and summary["retried"]:
            break
    else:
        pytest.fail("in 3 runs the SIGKILL never landed while a worker ran a task")
    assert before and all((out / "tasks" / n).read_bytes() == b for n, b in before.items())
    s0, t0 = _rows(ref)
    s1, t1 = _rows(out)
    assert s1.equals(s0) and t1.equals(t0)
    sessions = read_results(out)[0]
    retried = sessions[sessions["task_id"].isin(list(summary["retried"]))]
    assert len(retried) == len(summary["retried"])
    assert killed[0] not in set(retried["worker_pid"])  # the lost task ran again elsewhere


def _study_with(tmp_path: Path, name: str, condition: str) -> Path:
    """The tiny study, one subject, in a fixed order, with one more condition."""
    f = (
        tiny_study(tmp_path, name, "[S1]")
        .read_text()
        .replace(
            "unassisted: {components.assist.params.gain: 0.0}",
            "unassisted: {components.assist.params.gain: 0.0}\n  " + condition,
        )
        .replace("order: {scheme: abba}", "order: {scheme: fixed}")
    )
    (tmp_path / f"{name}.yaml").write_text(f)
    return tmp_path / f"{name}.yaml"


def _run_in_process(study: Path, out: Path, registry, retries: int):
    """``run_study`` in process; its summary and the kinds of the events it told."""
    events: list[str] = []
    summary = run_study(
        load_study(study),
        registry,
        out,
        InProcessExecutor(),
        retries=retries,
        events=lambda kind, **d: events.append(kind),
    )
    return summary, events


def test_a_failing_build_is_reported_not_dropped_nor_retried(tmp_path, registry):
    # the condition 'broken' names a subject the population does not have: a manifest error,
    # which the same manifest text repeats, so --retries does not run it again
    study = _study_with(tmp_path, "broken", "broken: {sim.params.subject: S9}")
    summary, events = _run_in_process(study, tmp_path / "out", registry, retries=1)
    assert summary["ran"] == 2 and len(summary["failed"]) == 1
    ((_, why),) = summary["failed"].items()
    assert "S9" in why and "deterministic, not retried" in why
    assert events.count("retry") == 0 and events.count("failed") == 1
    assert summary["retried"] == {}
    assert json.loads((tmp_path / "out" / "failed.json").read_text()) == summary["failed"]
    r = CliRunner().invoke(
        cli, ["study", str(study), "--out", str(tmp_path / "cli"), "--jobs", "1", "--quiet"]
    )
    assert r.exit_code == 2 and "S9" in r.output  # the CLI checks every session first


def test_sigterm_stops_an_in_process_study_without_failing_its_task(tmp_path):
    """SIGTERM while ``exokit study --jobs 1`` runs a session: the session ends (safe state,
    as any interrupted session), the study stops with exit 143 and says so, the interrupted
    task is not recorded as failed, and a re-run runs it. (Before, the session's end was
    taken for a deterministic fault and the study went on with the next task.)"""
    import subprocess
    import sys
    import time

    # S1 runs assisted (2 trials) first, then unassisted with 60 trials of 1.5 s
    study = tiny_study(tmp_path, "term", "[S1]")
    study.write_text(
        study.read_text().replace(
            "unassisted: {components.assist.params.gain: 0.0}",
            "unassisted: {components.assist.params.gain: 0.0, session.trials.count: 60}",
        )
    )
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "exokit.cli", "study", str(study), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--jobs", "1", "--no-report"], stderr=subprocess.PIPE, text=True, cwd=tmp_path
    )
    assert proc.stderr is not None
    for line in proc.stderr:
        if " done in " in line:  # the short session is stored; the long one is being built
            break
    time.sleep(1.5)  # inside the long session's loop (its build takes a fraction of that)
    proc.send_signal(signal.SIGTERM)
    rest = proc.stderr.read()
    assert proc.wait(timeout=120) == 143, rest
    assert "interrupted by SIGTERM" in rest and "FAILED" not in rest
    assert not (out / "failed.json").exists()
    assert len(list((out / "tasks").glob("*.session.parquet"))) == 1


def test_a_study_run_in_parts_keeps_every_parts_failures(tmp_path, registry):
    """Two ``--only`` runs into one folder, each with a failing build: failed.json (what the
    report lists) keeps both; a later run that stores a task drops its earlier failure."""
    study = _study_with(tmp_path, "parts", "broken8: {sim.params.subject: S8}")
    text = study.read_text().replace(
        "broken8: {sim.params.subject: S8}",
        "broken8: {sim.params.subject: S8}\n  broken9: {sim.params.subject: S9}",
    )
    study.write_text(text)
    out = tmp_path / "out"
    for level in ("broken8", "broken9"):
        run_study(
            load_study(study), registry, out, InProcessExecutor(), only={"condition": [level]}
        )
    failed = json.loads((out / "failed.json").read_text())
    assert sorted("S8" in why for why in failed.values()) == [False, True]
    assert sorted("S9" in why for why in failed.values()) == [False, True]
    (s8,) = [k for k, why in failed.items() if "S8" in why]
    ResultStore(out).write_failed({}, stored=[s8])
    assert [k for k in json.loads((out / "failed.json").read_text())] == [
        k for k in failed if k != s8
    ]
    ResultStore(out).write_failed({}, stored=list(failed))
    assert not (out / "failed.json").exists()


def test_a_seeded_sim_session_that_faults_is_not_retried(tmp_path, registry):
    """A biceps electrode lifts off 0.5 s into the session: the ADC driver faults. On the sim
    clock with its seed the session replays bit for bit, so a retry would fault at the same
    tick: it runs once and is reported (issue 13's finding: --retries 2 only repeated it)."""
    study = _study_with(
        tmp_path, "lifted", "lifted: {sim.twins.biceps_adc.faults: [{kind: liftoff, at: 0.5}]}"
    )
    summary, events = _run_in_process(study, tmp_path / "out", registry, retries=2)
    assert summary["ran"] == 2 and summary["retried"] == {}
    ((_, why),) = summary["failed"].items()
    assert "biceps_adc" in why and "lead-off" in why
    assert "deterministic, not retried" in why
    assert events.count("retry") == 0 and events.count("start") == 3


class _FlakyTransport(InProcessExecutor):
    """Runs tasks in process, but the first attempt of each ends as a hardware transport
    fault does (``TaskFailed`` not marked deterministic, as the worker reports a session
    on a hardware bus or a realtime clock)."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: set[str] = set()

    def poll(self, timeout: float):
        if self._queue and self._queue[0]["id"] not in self.seen:
            spec = self._queue.popleft()
            self.seen.add(spec["id"])
            return [(spec["id"], TaskFailed(f"{spec['id']}: bus can0 went bus-off"))]
        return super().poll(timeout)


def test_a_fault_that_may_not_repeat_is_retried(tmp_path, registry):
    summary = run_study(
        load_study(tiny_study(tmp_path, "flaky", "[S1]")),
        registry,
        tmp_path / "out",
        _FlakyTransport(),
        retries=1,
    )
    assert summary["failed"] == {} and summary["ran"] == summary["tasks"] == 4  # abba
    assert sorted(summary["retried"].values()) == [1, 1, 1, 1]


def test_which_sessions_reproduce_and_the_flag_survives_pickling(registry):
    """``reproduces``: the sim clock and no hardware device; a realtime clock may not. The
    flag crosses process boundaries (pool, Ray) with the exception."""
    import pickle

    from exokit.manifest import parse_manifest
    from exokit.session import build_session

    text = resolve_resource(ELBOW, None).read_text()
    for clock, expect in (("auto", True), ("sim", True), ("realtime", False)):
        m, lines = parse_manifest(text.replace("clock: auto", f"clock: {clock}", 1))
        session = build_session(m, registry, lines=lines)
        try:
            assert reproduces(session) is expect, clock
        finally:
            if session.world is not None:
                session.world.close()
    exc = pickle.loads(pickle.dumps(TaskFailed("x: fault", deterministic=True)))
    assert exc.deterministic and str(exc) == "x: fault"
    assert not pickle.loads(pickle.dumps(TaskFailed("x: bus-off"))).deterministic


def test_cli_study_json_and_dry_run(tmp_path):
    f = tiny_study(tmp_path, "cli", "[S1]")
    r = CliRunner().invoke(cli, ["study", str(f), "--dry-run", "--json"])
    assert r.exit_code == 0, r.output
    tasks = json.loads(r.output)["tasks"]
    assert [t["condition"] for t in tasks] == ["assisted", "unassisted", "unassisted", "assisted"]
    r = CliRunner().invoke(
        cli,
        [
            "study",
            str(f),
            "--out",
            str(tmp_path / "o"),
            "--jobs",
            "1",
            "--only",
            "condition=assisted",
            "--json",
            "--no-report",
            "--quiet",
        ],
    )
    assert r.exit_code == 0, r.output
    summ = json.loads(r.output)
    assert summ["ran"] == 2 and summ["tasks"] == 2 and summ["failed"] == {}
    r = CliRunner().invoke(cli, ["study", str(f), "--only", "subject=S7", "--dry-run"])
    assert r.exit_code == 2 and "no subject S7" in r.output


# -- progress ------------------------------------------------------------------------------
class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_progress_counts_and_eta(tmp_path, registry):
    import io

    from rich.console import Console

    from exokit.study.progress import StudyProgress

    ls = load_study(tiny_study(tmp_path, "p", "[S1]"))
    tasks = plan(ls, population_of(ls, registry))
    buf = io.StringIO()
    clock = _Clock()
    p = StudyProgress(Console(file=buf, width=200), clock=clock)
    p("plan", total=4, skipped=1, slots=2)
    assert p.eta() == float("inf")
    p("start", task=tasks[1])
    p("start", task=tasks[2])
    clock.t += 30.0
    p("done", task=tasks[1], wall_s=29.0)
    assert p.eta() == pytest.approx(30.0 / 1 * 2)  # elapsed / finished x left
    p("retry", task=tasks[2], error="worker died")
    p("failed", task=tasks[3], error="boom")
    lines = buf.getvalue().strip().splitlines()
    assert lines[0] == "study: 4 tasks, 1 already stored, 2 slot(s)"
    assert lines[1].startswith("elbow S1 unassisted done in 0:29 · 2/4 done (1 stored before)")
    assert "attempt failed, retrying: worker died" in lines[2]
    assert "FAILED: boom" in lines[3] and "1 failed" in lines[3]
    q = StudyProgress(Console(file=io.StringIO()), quiet=True)
    q("plan", total=1, skipped=0, slots=1)
    assert q.total == 1
