"""Seed 002 as exokit components: ``heel_strike`` (filter), ``promp_reference`` and
``gait_impedance`` (controllers), ``gait_pibb`` (learner, ``strategy`` P-I / PP-I / PIP-I).

Data flow per leg: shoe load -> heel_strike -> promp_reference (q_d of hip and knee at the
phase z = (t − t_HS)/T_L, T_L the last step's period, eq. 2) -> gait_impedance (eqs. 21-22)
-> joint torque commands, which the safety stage bounds like every command. gait_pibb reads
the heel strikes, the measured angles and (PIP-I) the cuff HRI torques, updates once per gait
step and publishes the new weights to promp_reference (a Tunable controller).
"""

from __future__ import annotations

import math
from typing import Any, Literal, cast

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt

from exokit.component import Component
from exokit.errors import ManifestError
from exokit.learner import Learner, PublishTarget, Tunable
from exokit.signals import PortSpec
from exokit_plugins.controllers import _rate_of_change

from .compensation import GaussianBasis
from .leg_dynamics import G_ACC, ImpedanceLaw, Link, SwingLeg, exo_models, exo_rod, leg_models
from .model_source import OPENSIM, load_promp
from .phase_detection import HeelStrikeDetector
from .pibb import PIBB
from .promp import VonMisesBasis
from .strategies import GaitLearnerCore


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


# -- heel strike --------------------------------------------------------------------------
class HeelStrikeParams(_Strict):
    # (not "on"/"off": YAML reads those as booleans)
    strike_load: PositiveFloat = Field(150.0, description="load (N) declaring a heel strike")
    swing_load: float = Field(50.0, ge=0.0, description="load (N) below which: swing")
    min_swing: float = Field(0.2, ge=0.0, description="shortest swing (s) that counts")


class HeelStrike(Component):
    """1.0 in the step a heel strike arrived (shoe load rising edge), else 0.0; ``stance``
    (if bound) is the detector's phase: 1.0 in stance, 0.0 in swing."""

    plugin_name = "heel_strike"
    kind = "filter"
    Params = HeelStrikeParams
    input_ports = {"in": PortSpec(unit="N", description="shoe load: one sum or the load cells")}
    output_ports = {
        "out": PortSpec(unit="1", samples_per_step=1, description="heel strike"),
        "stance": PortSpec(
            unit="1",
            samples_per_step=1,
            description="1.0 from a heel strike until the load falls below swing_load (toe "
            "off), else 0.0: the gait phase that picks eq. 22's model (optional)",
        ),
    }

    def check(self) -> None:
        p = self.params
        if not p.swing_load < p.strike_load:
            raise ManifestError(
                f"heel_strike {self.name!r}: swing_load must be below strike_load",
                path=f"components.{self.name}.params.swing_load",
                expected=f"below {p.strike_load:g} N",
                found=f"{p.swing_load:g}",
            )

    def configure(self) -> None:
        p = self.params
        self.detector = HeelStrikeDetector(p.strike_load, p.swing_load, p.min_swing)
        self._in, self._out = self.inputs["in"], self.outputs["out"].write
        stance = self.outputs.get("stance")
        self._stance = stance.write if stance is not None else None

    def activate(self) -> None:
        self.detector.reset()

    def step(self) -> None:
        t, v = self._in.block_with_times()
        if not len(t):
            return
        load = v.reshape(len(t), -1).sum(axis=1)
        self._out(1.0 if len(self.detector.process(t, load)) else 0.0)
        if self._stance is not None:
            self._stance(1.0 if self.detector.loaded else 0.0)


# -- ProMP reference ----------------------------------------------------------------------
class ReferenceParams(_Strict):
    model: str = Field(OPENSIM, description="offline ProMP: opensim_subject01 or an .npz path")
    weights: list[float] | None = Field(
        None, description="ω (hip block, knee block); None: the model's μ_ω"
    )
    compensation: list[float] | None = Field(None, description="ω_I of eq. 10 (rad)")
    n_basis: PositiveInt = 15
    width: PositiveFloat = 0.05
    first_period: PositiveFloat = Field(1.1, description="T_L (s) before two heel strikes")


class PrompReference(Tunable, Component):
    """q_d = Φ(z)ᵀω + Ψ(z)ᵀω_I (eq. 10) of hip and knee (rad); z holds at the end of a step
    that lasts longer than the last one (seed 002: "the generated angle keeps the last
    value"). Writes nothing before the first heel strike.

    The optional rate outputs are the same function's time derivatives at z = t/T_L (eqs.
    1-2, 5): q̇_d = (Φ'ᵀω + Ψ'ᵀω_I)/T_L, q̈_d = (Φ''ᵀω + Ψ''ᵀω_I)/T_L² (0 while z is held),
    exact within a step: no differencing of q_d, so a new step's reference (new ω, ω_I, T_L
    at the heel strike) changes them by the difference of the two steps' functions, not by
    a differenced jump (Δq fs² in q̈_d)."""

    plugin_name = "promp_reference"
    kind = "controller"
    Params = ReferenceParams
    input_ports = {"heel_strike": PortSpec(unit="1")}
    output_ports = {
        "hip": PortSpec(unit="rad"),
        "knee": PortSpec(unit="rad"),
        "hip_velocity": PortSpec(unit="rad/s", description="q̇_d of the hip (optional)"),
        "knee_velocity": PortSpec(unit="rad/s", description="q̇_d of the knee (optional)"),
        "hip_acceleration": PortSpec(unit="rad/s^2", description="q̈_d (optional)"),
        "knee_acceleration": PortSpec(unit="rad/s^2", description="q̈_d (optional)"),
    }

    @classmethod
    def tunable_parameters(cls, params: BaseModel) -> tuple[str, ...]:
        return ("weights", "compensation")

    def check(self) -> None:
        p = self.params
        n = 2 * p.n_basis
        for key in ("weights", "compensation"):
            v = getattr(p, key)
            if v is not None and len(v) != n:
                raise ManifestError(
                    f"promp_reference {self.name!r}: {key} has {len(v)} values",
                    path=f"components.{self.name}.params.{key}",
                    expected=f"{n} (hip and knee, {p.n_basis} each)",
                    found=str(len(v)),
                )
        try:
            self.promp = load_promp(p.model, p.n_basis, p.width)
        except ValueError as e:
            raise ManifestError(
                f"promp_reference {self.name!r}: {e}", path=f"components.{self.name}.params.model"
            ) from None

    def configure(self) -> None:
        self.check()
        self._hs = self.inputs["heel_strike"]
        self._hip, self._knee = self.outputs["hip"].write, self.outputs["knee"].write
        rates = [self.outputs.get(k) for k in _RATE_OUTPUTS]
        writes = [None if r is None else r.write for r in rates]
        self._rates = None if all(w is None for w in writes) else writes
        self._phi = VonMisesBasis(self.params.n_basis, self.params.width)
        self._psi = GaussianBasis(self.params.n_basis)
        self._load()

    def _load(self) -> None:
        p = self.params
        w = self.promp.mean if p.weights is None else np.asarray(p.weights, float)
        self._w = w.reshape(2, -1)
        wi = np.zeros(2 * p.n_basis) if p.compensation is None else np.asarray(p.compensation)
        self._wi = wi.reshape(2, -1)

    def apply_params(self, values: dict) -> None:
        super().apply_params(values)
        self.check()
        self._load()

    def activate(self) -> None:
        self._t_hs: float | None = None
        self._period = self.params.first_period

    def step(self) -> None:
        now = self.now
        if self._hs.ready and self._hs.value > 0.5 and self._hs.time >= now - 1e-9:
            if self._t_hs is not None:
                self._period = now - self._t_hs
            self._t_hs = now
        if self._t_hs is None:
            return
        z_now = (now - self._t_hs) / self._period
        z = np.array([min(z_now, 1.0 - 1e-9)])
        if self._rates is None:
            q = self._phi.phi(z)[0] @ self._w.T + self._psi.psi(z)[0] @ self._wi.T
        else:
            (phi, dphi, ddphi), (psi, dpsi, ddpsi) = (
                self._phi.derivatives(z),
                self._psi.derivatives(z),
            )
            q = phi[0] @ self._w.T + psi[0] @ self._wi.T
            if z_now >= 1.0 - 1e-9:  # held: the reference keeps its last value
                v = a = np.zeros(2)
            else:
                alpha = 1.0 / self._period  # eq. 2: z = α t
                v = alpha * (dphi[0] @ self._w.T + dpsi[0] @ self._wi.T)
                a = alpha**2 * (ddphi[0] @ self._w.T + ddpsi[0] @ self._wi.T)
            for write, x in zip(self._rates, (v[0], v[1], a[0], a[1]), strict=True):
                if write is not None:
                    write(float(x))
        self._hip(float(q[0]))
        self._knee(float(q[1]))


#: promp_reference's rate outputs and gait_impedance's matching inputs
_RATE_OUTPUTS = ("hip_velocity", "knee_velocity", "hip_acceleration", "knee_acceleration")
_RATE_INPUTS = tuple(f"desired_{k}" for k in _RATE_OUTPUTS)


# -- impedance with dynamics compensation --------------------------------------------------
class LinkParams(_Strict):
    mass: PositiveFloat
    length: PositiveFloat
    com: PositiveFloat
    inertia: PositiveFloat


class WearerParams(_Strict):
    body_mass: PositiveFloat = Field(description="the wearer's body mass (kg)")
    height: PositiveFloat = Field(description="the wearer's height (m)")


class ExoLinkParams(_Strict):
    mass: PositiveFloat = Field(description="kg")
    length: PositiveFloat = Field(description="m, proximal to distal joint")
    com: PositiveFloat | None = Field(None, description="m from the proximal joint; None: L/2")
    inertia: PositiveFloat | None = Field(None, description="kg m² about the COM; None: mL²/12")

    def link(self) -> Link:
        rod = exo_rod(self.mass, self.length)
        com = rod.com if self.com is None else self.com
        return Link(
            self.mass, self.length, com, rod.inertia if self.inertia is None else self.inertia
        )


class ExoParams(_Strict):
    thigh: ExoLinkParams = Field(
        ExoLinkParams(mass=2.0, length=0.434), description="exo thigh link (hip to knee axis)"
    )
    shank: ExoLinkParams = Field(
        ExoLinkParams(mass=1.2, length=0.435), description="exo shank link (knee to ankle)"
    )
    backpack: float = Field(6.0, ge=0.0, description="backpack frame on the pelvis (kg)")
    backpack_com: float = Field(0.15, ge=0.0, description="its COM above the hip axis (m)")
    reflected: float = Field(
        0.0, ge=0.0, description="the drive's reflected rotor inertia N²J per joint (kg m²)"
    )


class GaitImpedanceParams(_Strict):
    M: PositiveFloat = Field(1.0, description="target inertia, seed 002: 1")
    B: float = Field(5.0, ge=0.0, description="target damping (N m s/rad), seed 002: 5")
    K: float = Field(10.0, ge=0.0, description="target stiffness (N m/rad), seed 002: 10")
    thigh: LinkParams = LinkParams(mass=8.5, length=0.42, com=0.18, inertia=0.15)
    shank: LinkParams = LinkParams(mass=4.5, length=0.43, com=0.25, inertia=0.08)
    wearer: WearerParams | None = Field(
        None,
        description="the wearer's body mass and height: with it eq. 22's swing and stance "
        "models are built as ``carries`` says (instead of thigh/shank)",
    )
    exo: ExoParams = Field(default_factory=ExoParams, description="the exoskeleton's links")
    carries: Literal["exo", "wearer"] = Field(
        "exo",
        description="with wearer: exo = eq. 22 of the exoskeleton's own links and backpack "
        "frame (seed 002: 'the dynamic model of the exoskeleton'; the wearer's body mass "
        "only splits the frame between the shoes in double support); wearer = the wearer's "
        "segments (Winter) plus the exo's, the stance leg carrying the body the shoe measures",
    )
    stance_inertia: bool | Literal["reference", "measured"] = Field(
        False,
        description="stance τ_c's inertial term H q̈: false none, true or reference H q̈_d "
        "along the reference, measured H q̈ at the measured q̈ (the paper's τ_d + τ_c "
        "literally); leg_dynamics.ImpedanceLaw says why",
    )
    measured_acceleration: bool = Field(
        True,
        description="stance: eq. 21's M(q̈_d − q̈) with the measured q̈ (true) or M q̈_d "
        "alone (false); docs/seed002.md says why",
    )
    stance_form: Literal["sum", "model"] = Field(
        "sum",
        description="the stance law: sum = the paper's τ_d + τ_c (eq. 21 with the measured "
        "q̈), model = eq. 21's target through the stance model as in swing (no measured q̈); "
        "leg_dynamics.ImpedanceLaw says why",
    )
    friction: float = Field(0.0, ge=0.0, description="viscous b_f (N m s/rad), eq. 22 τ_f")
    derivative_cutoff: PositiveFloat = Field(
        20.0, description="low-pass (Hz) of the encoder's and q_d's differences (rates not bound)"
    )
    acceleration_cutoff: PositiveFloat | None = Field(
        None,
        description="low-pass (Hz, 2nd-order Butterworth) of the measured acceleration q̈, the "
        "difference of q̇ (the drive's velocity when hip_velocity/knee_velocity are bound, "
        "else the encoder's differenced); None: derivative_cutoff",
    )
    mode: Literal["impedance", "zero_torque"] = Field(
        "impedance",
        description="zero_torque: every joint's torque command is 0 N m, the exoskeleton "
        "transparent (seed 002's zero-torque mode, in which the offline model's walking "
        "data are collected)",
    )


def impedance_law(p: GaitImpedanceParams) -> ImpedanceLaw:
    """The law ``gait_impedance`` runs for its params (``carries``: the exo's models or the
    wearer-carrying ones; no wearer: the ``thigh``/``shank`` links, swing only)."""
    stance = None
    if p.wearer is None:
        leg = SwingLeg(Link(**p.thigh.model_dump()), Link(**p.shank.model_dump()), p.friction)
    elif p.carries == "wearer":
        w, e = p.wearer, p.exo
        leg, stance = leg_models(
            w.body_mass, w.height, e.thigh.mass, e.shank.mass, e.backpack, p.friction
        )
    else:
        e = p.exo
        exo_mass = e.backpack + 2 * (e.thigh.mass + e.shank.mass)
        leg, stance = exo_models(
            e.thigh.link(),
            e.shank.link(),
            e.backpack,
            e.backpack_com,
            G_ACC * (p.wearer.body_mass + exo_mass),
            e.reflected,
            p.friction,
        )
    return ImpedanceLaw(leg, p.M, p.B, p.K, stance, p.stance_inertia, p.stance_form)


class GaitImpedance(Component):
    """Eq. 21 on hip and knee through eq. 22's compensation (``leg_dynamics``): the swing
    model, and with ``stance`` and ``load`` bound (the heel_strike filter's phase and the
    shoe's load, N) the stance model while the shoe's load cells say stance;
    ``mode: zero_torque`` commands 0 N m instead (seed 002's zero-torque mode)."""

    plugin_name = "gait_impedance"
    kind = "controller"
    Params = GaitImpedanceParams
    input_ports = {
        "desired_hip": PortSpec(unit="rad"),
        "desired_knee": PortSpec(unit="rad"),
        "hip": PortSpec(unit="rad"),
        "knee": PortSpec(unit="rad"),
        "stance": PortSpec(unit="1", optional=True, description="1: stance (heel_strike)"),
        "load": PortSpec(unit="N", optional=True, description="the shoe's load"),
        "hip_velocity": PortSpec(unit="rad/s", optional=True, description="the drive's q̇"),
        "knee_velocity": PortSpec(unit="rad/s", optional=True, description="the drive's q̇"),
        **{
            k: PortSpec(
                unit="rad/s" if "velocity" in k else "rad/s^2",
                optional=True,
                description="the reference's own rate (promp_reference)",
            )
            for k in _RATE_INPUTS
        },
    }
    output_ports = {"hip": PortSpec(unit="N m"), "knee": PortSpec(unit="N m")}

    def check(self) -> None:
        p, where = self.params, f"components.{self.name}"
        if p.wearer is not None and {"thigh", "shank"} & p.model_fields_set:
            raise ManifestError(
                f"gait_impedance {self.name!r}: give the wearer or the thigh/shank links",
                path=f"{where}.params",
                expected="wearer (anthropometry) or thigh and shank, not both",
                found="both",
            )
        bound = {k for k in ("stance", "load") if k in self.inputs}
        if bound and (bound != {"stance", "load"} or p.wearer is None):
            raise ManifestError(
                f"gait_impedance {self.name!r}: the stance model needs the stance phase, "
                "the shoe load and the wearer",
                path=f"{where}.inputs" if p.wearer is not None else f"{where}.params.wearer",
                expected="inputs stance and load, params wearer {body_mass, height}",
                found=f"inputs {sorted(bound)}, wearer {'set' if p.wearer else 'not set'}",
            )
        for group, what in (
            (("hip_velocity", "knee_velocity"), "the drives' velocities"),
            (_RATE_INPUTS, "the reference's rates"),
        ):
            got = [k for k in group if k in self.inputs]
            if got and len(got) != len(group):
                raise ManifestError(
                    f"gait_impedance {self.name!r}: {what} need all of their inputs",
                    path=f"{where}.inputs",
                    expected=", ".join(group),
                    found=", ".join(got),
                )

    def configure(self) -> None:
        self.check()
        p = self.params
        self.law = impedance_law(p)
        self._phase = (
            (self.inputs["stance"], self.inputs["load"]) if "stance" in self.inputs else None
        )
        self._ins = [self.inputs[k] for k in ("desired_hip", "desired_knee", "hip", "knee")]
        self._out = (self.outputs["hip"].write, self.outputs["knee"].write)
        self._drive = [
            self.inputs[k] for k in ("hip_velocity", "knee_velocity") if k in self.inputs
        ]
        self._ref = [self.inputs[k] for k in _RATE_INPUTS if k in self.inputs]
        self.rates = JointRates(
            self.ctx.rate,
            p.derivative_cutoff,
            p.acceleration_cutoff,
            drive_velocity=bool(self._drive),
            reference_rates=bool(self._ref),
            acceleration=self._phase is not None,
        )

    def step(self) -> None:
        if self.params.mode == "zero_torque":
            self._out[0](0.0)
            self._out[1](0.0)
            return
        if not all(i.ready for i in self._ins):
            return
        if not all(i.ready for i in self._drive) or not all(i.ready for i in self._ref):
            return
        qd = np.array([self._ins[0].value, self._ins[1].value], float)
        q = np.array([self._ins[2].value, self._ins[3].value], float)
        drive = np.array([i.value for i in self._drive], float) if self._drive else None
        ref = np.array([i.value for i in self._ref], float) if self._ref else None
        dqd, ddqd, dq, ddq = self.rates(qd, q, drive, ref)
        if not self.params.measured_acceleration:
            ddq = None
        load = None
        if self._phase is not None:
            stance, shoe = self._phase
            if stance.ready and shoe.ready and stance.value > 0.5:
                load = float(np.sum(shoe.value))
        tau = self.law.torque(qd, dqd, ddqd, q, dq, load, ddq)
        self._out[0](float(tau[0]))
        self._out[1](float(tau[1]))


class JointRates:
    """q̇_d, q̈_d, q̇ and q̈ of hip and knee per tick, from what the rig gives (seed 002 eq. 21
    needs all four; the paper does not say how they are obtained).

    * q̇_d, q̈_d: the reference's own rates when bound (``promp_reference``'s analytic
      derivatives), else q_d differenced twice (``derivative_cutoff``: a backward
      difference, then a 2nd-order Butterworth low-pass, ``dsp.Differentiator``).
    * q̇: the drive's velocity (CiA 402 606C) when bound, else the encoder's position
      differenced as q_d is.
    * q̈ (only with ``acceleration``: the stance law's M q̈): q̇ differenced and low-passed
      at ``acceleration_cutoff`` (None: ``derivative_cutoff``), delay 1/(2 fs) + the
      low-pass's DC group delay √2/(2π f_c) (``Differentiator.delay``)."""

    def __init__(
        self,
        rate: float,
        cutoff: float,
        acceleration_cutoff: float | None = None,
        *,
        drive_velocity: bool = False,
        reference_rates: bool = False,
        acceleration: bool = True,
    ) -> None:
        d = [_rate_of_change(rate, cutoff) for _ in range(6)]  # q̇_d, q̈_d, q̇ per joint
        self._dqd, self._ddqd, self._dq = d[0:2], d[2:4], d[4:6]
        ca = cutoff if acceleration_cutoff is None else acceleration_cutoff
        self._ddq = [_rate_of_change(rate, ca) for _ in range(2)] if acceleration else None
        self.drive_velocity, self.reference_rates = drive_velocity, reference_rates

    def __call__(
        self,
        qd: np.ndarray,
        q: np.ndarray,
        drive: np.ndarray | None = None,
        ref: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """(q̇_d, q̈_d, q̇, q̈) from q_d and q (rad), the drive's q̇ (rad/s; used if
        ``drive_velocity``) and the reference's (q̇_d hip, knee, q̈_d hip, knee; used if
        ``reference_rates``); q̈ None without ``acceleration``."""
        if self.reference_rates and ref is not None:
            dqd, ddqd = ref[:2], ref[2:]
        else:
            d, dd = self._dqd, self._ddqd
            dqd = np.array([d[0](qd[0]), d[1](qd[1])])
            ddqd = np.array([dd[0](dqd[0]), dd[1](dqd[1])])
        if self.drive_velocity and drive is not None:
            dq = drive
        else:
            dq = np.array([self._dq[0](q[0]), self._dq[1](q[1])])
        ddq = None
        if self._ddq is not None:
            ddq = np.array([self._ddq[0](dq[0]), self._ddq[1](dq[1])])
        return dqd, ddqd, dq, ddq


# -- the learner --------------------------------------------------------------------------
class GaitLearnerParams(_Strict):
    target: str = Field(description="the promp_reference component to publish to")
    strategy: Literal["P-I", "PP-I", "PIP-I"] = "PIP-I"
    model: str = OPENSIM
    n_basis: PositiveInt = 15
    width: PositiveFloat = 0.05
    n_rollouts: PositiveInt = Field(10, description="K of eqs. 17-19")
    gamma: float = Field(0.1, gt=0.0, le=1.0, description="γ of eq. 18")
    explore_std: float = Field(0.02, ge=0.0, description="std of ε (rad), eq. 13")
    normalise: bool = True
    alpha_i: float = Field(0.01, description="α_I of eq. 12 (rad per N m)")
    min_step: PositiveFloat = Field(0.4, description="a shorter step (s) is not learned from")
    keep_cycles: bool = Field(
        False,
        description="keep each step's samples (phase, hip, knee) in the summary's cycles: "
        "the demonstrations of an offline model (offline_model)",
    )


class GaitPibb(Learner):
    """Once per gait step (at each heel strike), the strategy's update from the step just
    ended (``strategies.GaitLearnerCore``); publishes ω and ω_I to ``target``.

    Its summary's ``steps`` holds one record per learned step (what a study reads as its
    trials, ``trials: components.<name>.steps``; a gait step is not a fixed-length session
    trial, so the steps are the learner's own records): ``step`` (0 = the first complete
    step), ``strategy``, ``period_s``, ``mismatch_rad`` (the update's eq. 15 RMS over hip
    and knee of the step's reference at the step's phases), ``hri_Nm`` (mean |τ_HRI| over
    the step and both joints) with ``hri_hip_Nm`` / ``hri_knee_Nm`` when the HRI ports are
    connected, and ``tracking_rad`` (RMS of the commanded q_d − q over the step, both
    joints) when the ``desired_*`` ports take the reference actually commanded."""

    plugin_name = "gait_pibb"
    Params = GaitLearnerParams
    input_ports = {
        "heel_strike": PortSpec(unit="1"),
        "hip": PortSpec(unit="rad"),
        "knee": PortSpec(unit="rad"),
        "hri_hip": PortSpec(unit="N m", optional=True),
        "hri_knee": PortSpec(unit="N m", optional=True),
        "desired_hip": PortSpec(unit="rad", optional=True),
        "desired_knee": PortSpec(unit="rad", optional=True),
    }
    output_ports = {"mismatch": PortSpec(unit="rad", description="RMS step mismatch, eq. 15")}

    @classmethod
    def publish_targets(cls, params: Any) -> list[PublishTarget]:
        return [PublishTarget(params.target, ("weights", "compensation"))]

    def check(self) -> None:
        if self.params.strategy == "PIP-I" and not all(
            k in self.inputs for k in ("hri_hip", "hri_knee")
        ):
            raise ManifestError(
                f"gait_pibb {self.name!r}: strategy PIP-I needs the HRI torque",
                path=f"components.{self.name}.inputs",
                expected="hri_hip and hri_knee",
                found="not connected",
            )

    def configure(self) -> None:
        self.check()
        p = self.params
        self.promp = load_promp(p.model, p.n_basis, p.width)
        self.core = GaitLearnerCore(
            self.promp,
            p.strategy,
            PIBB(p.n_rollouts, p.gamma, p.explore_std, p.normalise),
            p.alpha_i,
        )
        self.core.rng = self.ctx.rng
        self._hri = "hri_hip" in self.inputs
        self._desired = "desired_hip" in self.inputs and "desired_knee" in self.inputs
        self._mismatch = self.outputs["mismatch"].write
        self.mismatches: list[float] = []
        self.steps: list[dict[str, Any]] = []
        self.cycles: list[dict[str, Any]] = []

    def activate(self) -> None:
        self._t_hs: float | None = None
        self._buf: list[tuple[float, ...]] = []

    def step(self) -> None:
        i, now = self.inputs, self.now
        hs = i["heel_strike"]
        if hs.ready and hs.value > 0.5 and hs.time >= now - 1e-9:
            if self._t_hs is not None and now - self._t_hs >= self.params.min_step:
                self._learn(now)
            self._t_hs, self._buf = now, []
        if self._t_hs is None or not (i["hip"].ready and i["knee"].ready):
            return
        row = [now, cast(float, i["hip"].value), cast(float, i["knee"].value)]
        if self._hri:
            row += [cast(float, i["hri_hip"].value), cast(float, i["hri_knee"].value)]
        if self._desired:
            if not (i["desired_hip"].ready and i["desired_knee"].ready):
                return
            row += [cast(float, i["desired_hip"].value), cast(float, i["desired_knee"].value)]
        if all(math.isfinite(x) for x in row):
            self._buf.append(tuple(row))

    def _learn(self, now: float) -> None:
        t_hs = self._t_hs
        if t_hs is None or len(self._buf) < 2 * self.params.n_basis:
            return
        a = np.array(self._buf)
        z = (a[:, 0] - t_hs) / (now - t_hs)
        tau = a[:, 3:5] if self._hri else None
        upd = self.core.end_of_step(z, a[:, 1:3], tau)
        self.mismatches.append(upd.mismatch)
        self._mismatch(upd.mismatch)
        self.steps.append(self._record(a, now - t_hs, upd.mismatch))
        if self.params.keep_cycles:
            self.cycles.append(
                {
                    "period_s": float(now - t_hs),
                    "z": z.tolist(),
                    "hip": a[:, 1].tolist(),
                    "knee": a[:, 2].tolist(),
                }
            )
        if self.params.strategy != "P-I":
            self.publish(
                self.params.target,
                {"weights": self.core.omega.tolist(), "compensation": self.core.omega_i.tolist()},
            )

    def _record(self, a: np.ndarray, period: float, mismatch: float) -> dict[str, Any]:
        """The step's record for ``steps`` (see the class docstring); a: the buffer rows."""
        rec: dict[str, Any] = {
            "step": len(self.steps),
            "strategy": self.params.strategy,
            "period_s": float(period),
            "mismatch_rad": mismatch,
        }
        if self._hri:
            tau = np.abs(a[:, 3:5])
            rec["hri_Nm"] = float(tau.mean())
            rec["hri_hip_Nm"], rec["hri_knee_Nm"] = (float(x) for x in tau.mean(axis=0))
        if self._desired:
            c = 5 if self._hri else 3
            err = a[:, c : c + 2] - a[:, 1:3]
            rec["tracking_rad"] = float(np.sqrt((err**2).sum(axis=1).mean()))
        return rec

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"strategy": self.params.strategy, "steps": self.steps}
        if self.params.keep_cycles:
            out["cycles"] = self.cycles
        return out
