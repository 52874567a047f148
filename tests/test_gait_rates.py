"""Seed 002 eq. 21's rates on the leg rig (issue 16): the ProMP reference's own q̇_d and q̈_d
(the derivatives of eqs. 1-2, 5 and 10, not differences of q_d), the measured q̈ as a
filtered difference of the drive's velocity against its analytic frequency response and
delay, the impedance law's terms against its command, and the rate inputs in a session."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exokit.errors import ManifestError
from exokit.executive import CyclicExecutive
from exokit_plugins.dsp import Differentiator
from exokit_plugins.gait.compensation import GaussianBasis
from exokit_plugins.gait.components import JointRates
from exokit_plugins.gait.leg_dynamics import G_ACC, ImpedanceLaw, exo_models, exo_rod
from exokit_plugins.gait.promp import VonMisesBasis

FS = 100.0


def test_basis_derivatives_are_those_of_the_basis():
    """φ', φ'' (eq. 5's von Mises, N 15, h 0.05) and ψ', ψ'' (the Gaussian Ψ of eq. 10)
    against central differences in z, and periodic where the basis is."""
    z, h = np.linspace(0.0, 0.999, 97), 1e-5
    vm, ga = VonMisesBasis(), GaussianBasis()
    for f, d1, d2 in ((vm.phi, vm.dphi, vm.ddphi), (ga.psi, ga.dpsi, ga.ddpsi)):
        num1 = (f(z + h) - f(z - h)) / (2 * h)
        num2 = (f(z + h) - 2 * f(z) + f(z - h)) / h**2
        assert np.allclose(d1(z), num1, atol=1e-6 * np.abs(num1).max())
        assert np.allclose(d2(z), num2, atol=1e-6 * np.abs(num2).max())
        assert np.allclose(d1(z).sum(axis=1), 0.0, atol=1e-9)  # Σφ = 1 for every z
        assert np.allclose(d2(z).sum(axis=1), 0.0, atol=1e-7)
    ends = np.array([0.0, 1.0])
    assert np.allclose(vm.ddphi(ends)[0], vm.ddphi(ends)[1])  # the gait cycle closes


def _exact(f: float, fc: float) -> complex:
    """The difference-then-Butterworth q̈ estimate's response to q̇ at f Hz, in closed form:
    fs (1 − e^{−jωT}) times the bilinear-transformed 2nd-order Butterworth at fc,
    1 / (1 + √2 s/Ω_c + (s/Ω_c)²) at s = jΩ, Ω = 2 fs tan(ωT/2), Ω_c = 2 fs tan(π fc/fs)."""
    w = 2 * math.pi * f / FS
    omega, omega_c = 2 * FS * math.tan(w / 2), 2 * FS * math.tan(math.pi * fc / FS)
    s = 1j * omega / omega_c
    return FS * (1 - np.exp(-1j * w)) / (1 + math.sqrt(2) * s + s * s)


@pytest.mark.parametrize("fc", [20.0, 40.0])
def test_measured_acceleration_frequency_response_and_delay(fc):
    """The stance law's q̈ (``JointRates`` with the drive's velocity): a sine q̇ in, the
    steady-state q̈ out has the closed-form gain and phase of ``_exact`` at 0.5-30 Hz; at
    gait frequencies it is q̈ delayed by ``Differentiator.delay`` (1/(2 fs) + the
    low-pass's DC group delay)."""
    rates = JointRates(FS, 20.0, fc, drive_velocity=True)
    t = np.arange(0, 40.0, 1 / FS)
    for f in (0.5, 2.0, 8.0, 15.0, 30.0):
        w = 2 * math.pi * f
        v = np.sin(w * t)
        out = np.array(
            [rates(np.zeros(2), np.zeros(2), np.array([x, -x]))[3] for x in v]
        )  # (hip, knee): the knee's input is −v
        tail = t > 20.0
        basis = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail])])
        a, b = np.linalg.lstsq(basis, out[tail, 0], rcond=None)[0]
        got = complex(a, b)  # a sin + b cos = |G| sin(ωt + arg G) with G = a + jb
        assert abs(got) == pytest.approx(abs(_exact(f, fc)), rel=1e-6)
        assert np.angle(got) == pytest.approx(np.angle(_exact(f, fc)), abs=1e-6)
        assert np.allclose(out[:, 1], -out[:, 0])
    # slow: the estimate is the true q̈ a fixed delay later
    delay = Differentiator(FS, "backward", fc).delay
    f = 0.5
    w = 2 * math.pi * f
    lag = (math.pi / 2 - np.angle(_exact(f, fc))) / w  # the true q̈ of sin leads by 90°
    assert lag == pytest.approx(delay, rel=0.01)
    assert delay < (0.011 if fc == 40.0 else 0.017)  # s


def test_terms_sum_to_the_command_in_swing_and_both_stance_forms():
    swing, stance = exo_models(exo_rod(2.0, 0.434), exo_rod(1.2, 0.435), 6.0, 0.15, 786.0, 0.2)
    rng = np.random.default_rng(3)
    for form, inertia in (("sum", False), ("sum", "measured"), ("sum", True), ("model", False)):
        law = ImpedanceLaw(swing, stance=stance, stance_inertia=inertia, stance_form=form)
        for _ in range(20):
            qd, dqd, ddqd, q, dq, ddq = (rng.normal(0, 1, 2) for _ in range(6))
            for load in (None, 500.0):
                tau = law.torque(qd, dqd, ddqd, q, dq, load, ddq)
                terms = law.terms(qd, dqd, ddqd, q, dq, load, ddq)
                assert np.allclose(sum(terms.values()), tau, atol=1e-9)
                if load is None:  # swing: the target through the model, K = H M⁻¹ K e
                    H = swing.matrices(q, dq)[0]
                    assert np.allclose(terms["K"], H @ (10.0 * (qd - q)), atol=1e-12)
                elif form == "sum":
                    assert np.allclose(terms["K"], 10.0 * (qd - q))
                    assert np.allclose(terms["M"], ddqd - ddq)


RATES = """
session: {{duration: 3.0}}
devices:
  hip_act: {{driver: t_spy, rate: 100, commands: {{cmd: {{signal: tau_hip, min: -25, max: 25, safe: 0}}}}}}
  knee_act: {{driver: t_spy, rate: 100, commands: {{cmd: {{signal: tau_knee, min: -25, max: 25, safe: 0}}}}}}
components:
  load: {{plugin: sine, rate: 100, outputs: {{out: load}}, params: {{amplitude: 400, frequency: 1.0, offset: 300, unit: N}}}}
  hs: {{plugin: heel_strike, rate: 100, inputs: {{in: load}}, outputs: {{out: hs}}}}
  ref: {{plugin: promp_reference, rate: 100, inputs: {{heel_strike: hs}}, params: {{first_period: 0.8}},
        outputs: {{hip: qd_hip, knee: qd_knee, hip_velocity: vd_hip, knee_velocity: vd_knee,
                  hip_acceleration: ad_hip, knee_acceleration: ad_knee}}}}
  q: {{plugin: constant, rate: 100, outputs: {{out: q}}, params: {{value: 0.25, unit: rad}}}}
  v: {{plugin: constant, rate: 100, outputs: {{out: v}}, params: {{value: 0.5, unit: rad/s}}}}
  imp: {{plugin: gait_impedance, rate: 100,
        inputs: {{desired_hip: qd_hip, desired_knee: qd_knee, hip: q, knee: q{extra}}},
        outputs: {{hip: tau_hip, knee: tau_knee}}}}
  keep: {{plugin: zero_order_hold, rate: 0.2, inputs: {{in: tau_knee}}, outputs: {{out: k1}}}}
  keep2: {{plugin: zero_order_hold, rate: 0.2, inputs: {{in: ad_knee}}, outputs: {{out: k2}}}}
  keep3: {{plugin: zero_order_hold, rate: 0.2, inputs: {{in: qd_knee}}, outputs: {{out: k3}}}}
  keep4: {{plugin: zero_order_hold, rate: 0.2, inputs: {{in: vd_knee}}, outputs: {{out: k4}}}}
  keep5: {{plugin: zero_order_hold, rate: 0.2, inputs: {{in: hs}}, outputs: {{out: k5}}}}
  keep6: {{plugin: zero_order_hold, rate: 0.2, inputs: {{in: vd_hip}}, outputs: {{out: k6}}}}
  keep7: {{plugin: zero_order_hold, rate: 0.2, inputs: {{in: ad_hip}}, outputs: {{out: k7}}}}
  keep8: {{plugin: zero_order_hold, rate: 0.2, inputs: {{in: qd_hip}}, outputs: {{out: k8}}}}
"""
BOUND = (
    ", hip_velocity: v, knee_velocity: v, desired_hip_velocity: vd_hip, "
    "desired_knee_velocity: vd_knee, desired_hip_acceleration: ad_hip, "
    "desired_knee_acceleration: ad_knee"
)


def test_the_reference_rates_reach_the_law_in_a_session(build):
    """promp_reference's rates are eq. 1's derivatives at the step's phase (α = 1/T_L), zero
    while z is held at the step's end; gait_impedance uses them and the drive's q̇."""
    s = build(RATES.format(extra=BOUND))
    assert CyclicExecutive(s).run()["exit"] == "completed"
    t_hs, hs = s.signals["hs"].since(0)[:2]
    strikes = t_hs[hs > 0.5]
    t, ad = s.signals["ad_knee"].since(0)[:2]
    vd = s.signals["vd_knee"].since(0)[1]
    qd = s.signals["qd_knee"].since(0)[1]
    ref = s.components["ref"]
    w = ref.promp.mean[15:]
    basis = VonMisesBasis()
    period = strikes[1] - strikes[0]
    sel = (t >= strikes[1]) & (t < strikes[1] + period - 1e-9)
    z = (t[sel] - strikes[1]) / period
    assert np.allclose(vd[sel], basis.dphi(z) @ w / period, atol=1e-9)
    assert np.allclose(ad[sel], basis.ddphi(z) @ w / period**2, atol=1e-9)
    # the same within a step as a difference of q_d would give, without its jumps
    mid = sel & (t > strikes[1] + 0.05) & (t < strikes[1] + period - 0.05)
    num = np.gradient(qd, t)[mid]
    assert np.abs(num - vd[mid]).max() < 0.02 * np.abs(vd[mid]).max()
    # the first step (1.0 s) outlasts first_period (0.8 s): z is held at its end from
    # 0.8 s on, and so are q_d (constant) and its rates (0)
    held = (t >= strikes[0] + 0.8 + 1e-9) & (t < strikes[1] - 1e-9)
    assert held.sum() >= 15
    assert np.all(vd[held] == 0.0) and np.all(ad[held] == 0.0) and np.ptp(qd[held]) == 0.0
    # the law's command: the swing law at the reference's rates and the drive's 0.5 rad/s
    law = s.components["imp"].law
    tau = s.signals["tau_knee"].since(0)[1]
    i = int(np.flatnonzero(sel)[10])
    vh = s.signals["vd_hip"].since(0)[1][i]
    ah = s.signals["ad_hip"].since(0)[1][i]
    qh = s.signals["qd_hip"].since(0)[1][i]
    expect = law.torque(
        np.array([qh, qd[i]]),
        np.array([vh, vd[i]]),
        np.array([ah, ad[i]]),
        np.full(2, 0.25),
        np.full(2, 0.5),
    )
    assert tau[i] == pytest.approx(expect[1], abs=1e-12)


def test_rate_inputs_come_in_complete_groups(build):
    half = RATES.format(extra=", hip_velocity: v")
    with pytest.raises(ManifestError, match="drives' velocities need all"):
        build(half)
    part = RATES.format(extra=", desired_hip_velocity: vd_hip, desired_knee_velocity: vd_knee")
    with pytest.raises(ManifestError, match="reference's rates need all"):
        build(part)


def test_exo_total_weight_splits_the_frame():
    """The wearer's body mass only sets the frame's share: 786 N of wearer and exo."""
    _, stance = exo_models(exo_rod(2.0, 0.434), exo_rod(1.2, 0.435), 6.0, 0.15, 786.0)
    assert stance.carried_mass(393.0) == pytest.approx(3.0)
    assert abs(G_ACC * (67.7 + 6.0 + 2 * 3.2) - 785.8) < 0.1


def _bare_link(inertia: float, cutoff: float, seconds: float = 3.0) -> np.ndarray:
    """|q| at each 100 Hz tick of a bare link (``inertia`` kg m², no gravity, torque held
    10 ms, integrated at 1 kHz) under the stance law's eq. 21 about q_d = 0 with M = 1, B = 5,
    K = 10: τ = −M q̈ − B q̇ − K q, q̇ the drive's (exact) velocity, q̈ ``JointRates``' estimate
    at ``cutoff``; from q = 0.05 rad at rest."""
    rates = JointRates(FS, 20.0, cutoff, drive_velocity=True)
    q, v, tau, out = np.array([0.05, 0.0]), np.zeros(2), np.zeros(2), []
    for k in range(round(seconds * 1000)):
        if k % 10 == 0:
            _, _, dq, ddq = rates(np.zeros(2), q, v.copy(), None)
            tau = -1.0 * ddq - 5.0 * dq - 10.0 * q
            out.append(abs(q[0]))
        v = v + tau / inertia * 1e-3
        q = q + v * 1e-3
    return np.array(out)


@pytest.mark.parametrize("cutoff", [20.0, 40.0])
def test_the_measured_acceleration_term_destabilises_a_light_link(cutoff):
    """Eq. 21's −M q̈ is acceleration feedback of gain M = 1 kg m²: through the 100 Hz
    estimate (delay and low-pass) a link lighter than the gain diverges, a heavier one
    settles (the term then adds M to its inertia). The exo's knee drives ≈ 0.28 kg m² (its shank
    link and rotor; docs/seed002.md): on this bare link unstable with either cut-off (the
    thresholds, by bisection: J ≈ 0.59 kg m² at 20 Hz, 0.92 at 40 Hz)."""
    light, heavy = _bare_link(0.28, cutoff), _bare_link(2.0, cutoff)
    assert light[-100:].max() > 100 * light[:100].max()  # grows without bound
    # decays about as (J + M) ë + B ė + K e = 0 does (its envelope e^{−B t / (2 (J + M))}:
    # 0.19 two seconds later)
    assert heavy[-100:].max() < 0.3 * heavy[:100].max()
