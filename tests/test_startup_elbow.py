"""The elbow's start-up path: what a short ``exokit run`` of a sim rig imports, and that the
plain kernels it runs on instead of numba's give the same session.

Like tests/test_startup_path.py (the quickstart's), the import checks run in fresh
interpreters, so ``sys.modules`` says what a start-up really imported; nothing here
measures time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest
from conftest import REPO

from exokit import compiled

CLI = textwrap.dedent("""
    import json, sys
    from exokit.cli import main
    sys.argv = ["exokit", *sys.argv[1:]]
    try:
        main()
    except SystemExit as e:
        code = e.code
    mods = ("numba", "scipy.signal", "scipy.optimize", "exokit_sim.world_leg")
    print(json.dumps({"code": code, **{m: m in sys.modules for m in mods}}))
""")

SESSION = textwrap.dedent("""
    import hashlib, json, sys
    from exokit.executive import CyclicExecutive
    from exokit.manifest import load_manifest
    from exokit.registry import Registry
    from exokit.session import build_session

    m, lines, text = load_manifest("manifests/elbow_pam_sim.yaml")
    s = build_session(m, Registry.discover(), file="manifests/elbow_pam_sim.yaml",
                      lines=lines, text=text, duration=1.0)
    summary = CyclicExecutive(s).run()
    digest = hashlib.sha256()
    for name in sorted(n for n in s.signals if not n.startswith("exokit.timing.")):
        digest.update(name.encode() + s.signals[name].vbuf.tobytes())
    print(json.dumps({"exit": summary["exit"], "digest": digest.hexdigest(),
                      "kernel": s.components["biceps_band"].filter.kernel_name,
                      "numba": "numba" in sys.modules}))
""")


def _env(tmp_path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != compiled.ENV}
    env["EXOKIT_PLUGIN_INDEX"] = str(tmp_path / "index.json")
    return {**env, **extra}


def _python(args: list[str], env: dict[str, str]) -> dict:
    r = subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, env=env, cwd=REPO, timeout=300
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.splitlines()[-1])


def test_a_short_elbow_run_and_a_validate_start_without_numba(tmp_path):
    env = _env(tmp_path)
    run = ["-c", CLI, "run", "manifests/elbow_pam_sim.yaml", "--duration", "0.004", "--quiet"]
    _python(run, env)  # builds the plugin index (a first run imports every plugin)
    short = _python(run, env)
    assert short["code"] in (0, None)
    assert not short["numba"], "a 4 ms run must not load numba (≈ 0.45 s CPU)"
    checked = _python(["-c", CLI, "validate", "manifests/elbow_pam_sim.yaml"], env)
    assert checked["code"] in (0, None) and not checked["numba"]


def test_a_bench_rig_run_imports_no_scipy_signal_since_semg_and_gait_cycles_defer_it(tmp_path):
    """The bench rig has no wearer, so no sEMG is synthesised: the sEMG module (which every
    sim world imports) and the leg world's gait cycles (the sim plugin imports every world)
    name scipy.signal but import it only when called. (Every rig with a wearer calls it:
    the sEMG generator designs and runs its filters with scipy.signal.)"""
    env = _env(tmp_path)
    run = ["-c", CLI, "run", "manifests/bench_rig_sim.yaml", "--duration", "0.004", "--quiet"]
    _python(run, env)
    out = _python(run, env)
    assert out["code"] in (0, None)
    assert out["exokit_sim.world_leg"]  # the sim plugin imports every world ...
    assert not out["scipy.signal"] and not out["scipy.optimize"]  # ... but not scipy.signal
    assert not out["numba"]


def test_the_deferred_scipy_modules_still_work_when_called():
    probe = textwrap.dedent("""
        import sys
        from exokit_models import gait_cycles
        from exokit_sim import semg
        before = "scipy.signal" in sys.modules or "scipy.optimize" in sys.modules
        sos = semg.shwedyk_sos(1000.0)
        import numpy as np
        t = np.arange(0, 3, 0.01)
        hs = gait_cycles.heel_strikes(t, 30 + 30 * np.sin(2 * np.pi * t))
        print(before, sos.shape, len(hs), "scipy.signal" in sys.modules)
    """)
    r = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO, timeout=300
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "(2,", "6)", "3", "True"]


@pytest.mark.parametrize("numba", [pytest.param(True, id="numba"), False])
def test_the_elbow_session_is_bit_identical_on_the_plain_kernels(tmp_path, numba):
    if numba:
        pytest.importorskip("numba")
    on = _python(["-c", SESSION], _env(tmp_path, EXOKIT_COMPILED="1" if numba else "auto"))
    off = _python(["-c", SESSION], _env(tmp_path, EXOKIT_COMPILED="0"))
    assert on["exit"] == off["exit"] == "completed"
    assert off["kernel"] == "python" and not off["numba"]
    if numba:
        assert on["kernel"] == "numba" and on["numba"]
    assert on["digest"] == off["digest"]


def test_compiled_kernels_are_wanted_unless_the_session_is_short_or_the_user_says(monkeypatch):
    monkeypatch.delenv(compiled.ENV, raising=False)
    monkeypatch.setattr(compiled, "_planned", None)
    monkeypatch.delitem(sys.modules, "numba", raising=False)
    assert compiled.wanted()  # library use: nothing planned, as before
    compiled.plan_session(0.004)
    assert not compiled.wanted()
    compiled.plan_session(compiled.MIN_SESSION_S)
    assert compiled.wanted()
    compiled.plan_session(1.0)
    monkeypatch.setenv(compiled.ENV, "1")
    assert compiled.wanted() and not compiled.forbidden()
    monkeypatch.setenv(compiled.ENV, "off")
    compiled.plan_session(100.0)
    assert not compiled.wanted() and compiled.forbidden()
    compiled.plan_session(float("nan"))
    assert compiled.planned_session() is None
    monkeypatch.setenv(compiled.ENV, "maybe")
    with pytest.raises(ValueError, match="EXOKIT_COMPILED='maybe': expected 1"):
        compiled.check_environment()


def test_a_bad_exokit_compiled_is_a_one_line_usage_error(monkeypatch):
    from click.testing import CliRunner

    from exokit.cli import cli

    monkeypatch.setenv(compiled.ENV, "sometimes")
    r = CliRunner().invoke(cli, ["run", str(REPO / "manifests/quickstart.yaml"), "--duration", "1"])
    assert r.exit_code == 2
    assert "EXOKIT_COMPILED='sometimes': expected 1 (always), 0 (never) or auto" in r.output
