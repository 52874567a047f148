"""The simulated walker of the leg rig: gait intent from real gait, joint impedance, adaptation.

* **Intent** (``GaitIntent``): the mean gait cycle of hip flexion, knee flexion and ankle
  dorsiflexion of OpenSim's subject01 walking trials (``../shared/data/gait/opensim``, 60 Hz;
  OpenSim's knee angle is negative in flexion, ``exokit_models.gait_cycles`` turns it
  flexion-positive), every cycle from heel strike, fitted by a Fourier series of
  ``HARMONICS`` harmonics in the phase z ∈ [0, 1) (tabulated for the hot path). The legs
  start half a cycle apart.
* **Variation per subject** (``GaitStyle``): stride period (cadence), amplitude (× the
  excursion about the cycle mean), a knee phase offset, stride-to-stride variability of period
  and amplitude (drawn per stride from the session's seed), and a self-selected pace that
  drifts slowly (an Ornstein-Uhlenbeck process in the log of the stride period, time constant
  ``drift_time``). The self-paced treadmill's belt follows the walker's pace: the belt speed
  each stride is the stance foot's speed in the intent (mid-stance, foot flat).
  With Winter's segment proportions the mean OpenSim cycle stands on its forefoot in
  mid-stance (the foot 6-7° toe-down) and brings its heel to the belt at ≈ 0.9 of the cycle,
  still swinging forward; so the walker (issue 16):

  * lays the foot flat in mid-stance (``ANKLE_ZERO``: OpenSim's ankle zero is its foot
    model's, not our sole's), and adds up to ``CLEARANCE`` (12°) of ankle dorsiflexion over
    swing (a sin² window) for toe clearance;
  * places its foot in terminal swing (``Walker._landing``, from ``LAND_START``): the ankle
    goes from the intent's path to the intent's heel-strike point arriving at the belt's
    speed (swing-leg retraction, Seyfarth et al. 2003), the sole comes down to ``HOVER``
    above contact by ``LAND_GLIDE`` and then glides down to meet the belt at ``LAND_SPEED``
    (Winter 1992: heel contact at ≈ 0.05-0.2 m/s), on a C² path (its accelerations are the
    swing feed-forward's); hip and knee from the two-link inverse
    kinematics with the knee softly kept ≈ ``KNEE_CONTACT`` (5°) flexed, the foot at the
    intent's angle (toe up: heel first); it sees the belt, so a pelvis below its target
    lifts the foot as much;
  * after each clock reset (heel strike or the cycle's end) moves on from the reference it
    had (``Walker.reference``: a critically damped blend, ``BLEND_TIME``), and the pelvis
    target likewise, instead of stepping to the new cycle's start;
  * starts in mid-stance (``START_PHASE``) with the sole pressed in (``start_height``); the
    ``leg`` world walks ``WARMUP`` s before the session's first tick.

  Each leg has its own gait clock, reset at each heel strike the walker feels in late swing
  (phase resetting, as people do on a treadmill) and pulled to half a cycle from the other's
  (``COUPLING``). The intended pelvis height is where the intent's lowest sole point
  touches the belt (``SINK`` below it); the pelvis guide's soft spring pulls towards it.
* **Muscles** as joint impedance about the intent (the person "insists on their own walking
  way", seed 002 §4): τ = τ_bias + K (q_int − q) + B (q̇_int − q̇), K per kg of body mass
  (hip 2.5, knee 1.5, ankle 3.0 N m/rad/kg, × the style's ``stiffness``; walking quasi-
  stiffness of this order: Shamaei et al. 2013), B = 0.08 K s (ankle 0.04 K s). The bias holds
  the own leg against gravity in swing and carries the body's weight in stance: a vertical
  support force share(z)·((M − m_leg)·g + lift) at a centre of pressure rolling heel →
  forefoot (hip, knee, ankle: the static J^T map of a vertical force there), ``lift`` being
  the walker's own regulation of its pelvis height (``HEIGHT_GAIN``, ``HEIGHT_DAMPING``,
  bounded by ``LIFT_CAP`` of the body weight): the legs, not the guide, carry the weight.
  The swing's feed-forward (gravity and the double pendulum's inertia) includes the exo
  links the leg wears and the drives' reflected inertia (a person walking in the device
  moves what it wears), for accelerations bounded by ``ACC_CAP``.
  The share ramps over double support (z 0-0.12 loading, 0.5-0.62 unloading), gated by the
  load the walker feels under its foot.
* **Adaptation to the exoskeleton** (``exokit_sim.adaptation.AdaptationMemory``, the two-
  state model of Smith et al. 2006), per stride: the feedback torque the walker needed over
  each phase bin becomes feedforward (fast and slow states, the subject's rates); a cuff
  torque that keeps pushing is thus met by learned counter-torque, one that helps is relied on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from exokit_models.gait_cycles import FILES, GAIT_DIR, gait_cycles
from exokit_sim.adaptation import AdaptationMemory
from exokit_sim.rig_leg import LEG_JOINTS, SIDES, LegRig
from exokit_sim.subjects import Subject

__all__ = ["GaitIntent", "GaitStyle", "Walker", "gait_intent"]

HARMONICS = 8
#: joint impedance per kg of body mass (N m/rad/kg) and damping time (s), hip knee ankle
STIFFNESS_PER_KG = (2.5, 1.5, 3.0)
DAMPING_TIME = (0.08, 0.08, 0.04)
#: stance phase boundaries of the intent (heel strike 0, opposite toe-off, opposite heel
#: strike, toe-off), cycle fraction
LOADING_END, UNLOADING_START, TOE_OFF = 0.12, 0.5, 0.62
#: the right leg's phase at the start: mid-stance, the foot flat and the other leg swinging
#: (the walk starts without a heel strike; ``start_height`` presses the sole in)
START_PHASE = 0.2
BINS = 50  # phase bins of the adaptation memory
TABLE = 1000  # points of the tabulated intent per cycle (max interpolation error ~1e-5 rad)
#: the walker's own regulation of its pelvis height (N/m, N s/m): the stance legs' support
#: force is the body weight plus this feedback towards the intended height
HEIGHT_GAIN, HEIGHT_DAMPING = 6.0e4, 3.0e3
LIFT_CAP = 1.0  # x body weight: bounds the height feedback
#: the pelvis guide's target below the height where the intent's lowest sole point touches
SINK = 0.004  # m (about the belt's static compression under the body weight)
#: added to the intent's ankle dorsiflexion (rad): OpenSim's ankle zero is its foot model's,
#: not our sole's; this lays the foot flat in mid-stance (module docstring)
ANKLE_ZERO = math.radians(6.5)
#: extra ankle dorsiflexion (rad) at mid-swing, for toe clearance (module docstring)
CLEARANCE = math.radians(12.0)
#: terminal swing from this phase: the walker places its heel (``Walker._landing``), coming
#: down at LAND_SPEED (m/s); LAND_EPS: the phase step of its numerical derivatives
LAND_START, LAND_SPEED, LAND_EPS = 0.8, 0.1, 1e-3
#: m, the scale of the sole's soft lowest point: wide enough that the landing's reference
#: accelerations stay smooth where the lowest point passes from toe to heel (foot flat at
#: z ≈ 0.92; with 5 mm the knee's reference acceleration spiked to ≈ 270 rad/s² there)
SOFT_MIN = 0.015
#: the landing's glide: from this phase the sole comes down from HOVER (m) above contact
LAND_GLIDE, HOVER = 0.93, 0.03
SAG_FADE = 0.25  # fraction of the landing window over which the pelvis sag is taken in
#: the landing knee's soft floor (rad) and its softness (rad)
KNEE_CONTACT, KNEE_SOFT = math.radians(5.0), math.radians(4.0)
#: bound (rad/s²) of the accelerations the swing feed-forward is computed for (a person does
#: not drive its limb with the landing's numerical peaks; walking's joint accelerations stay
#: within ≈ 100-200 rad/s², Winter 2009)
ACC_CAP = 300.0
#: time constant (s) of the transition to the new cycle's reference after a clock reset,
#: dropped after BLEND_END time constants
BLEND_TIME, BLEND_END = 0.05, 8.0
START_BLEND = 0.25  # s, the same from rest at the start of the walk
#: the walker feels its foot down above this load and up below the lower one (N)
FEEL_DOWN, FEEL_UP = 100.0, 20.0
#: a foot coming down after this phase of its swing resets the gait clock (heel strike)
RESET_AFTER = 0.85
#: rate (1/s) at which the two legs' clocks are pulled back to half a cycle apart
COUPLING = 2.0


class GaitIntent:
    """Periodic hip/knee/ankle angles (rad) over the gait phase: a Fourier series."""

    def __init__(self, coef: np.ndarray) -> None:
        self.coef = coef  # (1 + 2H, 3): mean, cos k, sin k
        self.mean = coef[0].copy()
        self._k = 2.0 * math.pi * np.arange(1, HARMONICS + 1)

    @classmethod
    def fit(cls, cycles: list[tuple[np.ndarray, np.ndarray]]) -> GaitIntent:
        z = np.concatenate([c[0] for c in cycles])
        y = np.concatenate([c[1] for c in cycles])
        return cls(np.linalg.lstsq(_design(z), y, rcond=None)[0])

    def at(self, z: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Angles (3,) and their first and second phase derivatives (3,) at phase ``z``."""
        a = self._k * z
        c, s = np.cos(a), np.sin(a)
        H = HARMONICS
        ca, sa = self.coef[1 : H + 1], self.coef[H + 1 :]
        q = self.coef[0] + c @ ca + s @ sa
        dq = (-s * self._k) @ ca + (c * self._k) @ sa
        k2 = self._k * self._k
        ddq = (-c * k2) @ ca + (-s * k2) @ sa
        return q, dq, ddq


def _design(z: np.ndarray) -> np.ndarray:
    k = 2.0 * math.pi * np.arange(1, HARMONICS + 1)
    a = np.outer(z, k)
    return np.hstack([np.ones((len(z), 1)), np.cos(a), np.sin(a)])


@lru_cache(maxsize=1)
def gait_intent() -> GaitIntent:
    """The mean cycle of every complete cycle of both legs in both subject01 files (rad)."""
    cycles = [
        (z, y)
        for f in FILES
        for s in "rl"
        for _, z, y in gait_cycles(GAIT_DIR / f, s, deg=False, ankle=True)
    ]
    return GaitIntent.fit(cycles)


@dataclass(frozen=True)
class GaitStyle:
    """How one person walks (see the module docstring)."""

    stride_period: float = 1.1  # s, self-selected at the start
    amplitude: float = 1.0  # x the mean cycle's excursion
    knee_phase: float = 0.0  # cycle fraction the knee pattern leads the hip's
    period_cv: float = 0.02  # stride-to-stride SD of the period, fraction
    amplitude_cv: float = 0.03  # stride-to-stride SD of the amplitude, fraction
    pace_drift: float = 0.03  # stationary SD of the slow log-period drift
    drift_time: float = 30.0  # s
    stiffness: float = 1.0  # x STIFFNESS_PER_KG

    def __post_init__(self) -> None:
        for f in ("stride_period", "amplitude", "drift_time", "stiffness"):
            if not getattr(self, f) > 0:
                raise ValueError(f"GaitStyle.{f}: expected > 0, found {getattr(self, f)!r}")
        for f in ("period_cv", "amplitude_cv", "pace_drift"):
            if not 0 <= getattr(self, f) < 0.3:
                raise ValueError(f"GaitStyle.{f}: expected 0 .. 0.3, found {getattr(self, f)!r}")


def _ramp(z: float) -> float:
    """Share of the body weight the leg at phase z carries (double-support ramps)."""
    if z < LOADING_END:
        return z / LOADING_END
    if z < UNLOADING_START:
        return 1.0
    if z < TOE_OFF:
        return (TOE_OFF - z) / (TOE_OFF - UNLOADING_START)
    return 0.0


class Walker:
    """The person on the treadmill: sets the rig's wearer impedances every control step."""

    def __init__(
        self,
        subject: Subject,
        style: GaitStyle,
        rig: LegRig,
        rng: np.random.Generator,
        intent: GaitIntent | None = None,
    ) -> None:
        self.subject, self.style, self.rig, self.rng = subject, style, rig, rng
        self.intent = intent or gait_intent()
        m = subject.body_mass
        s = style.stiffness
        self.K = [k * m * s for k in STIFFNESS_PER_KG]
        self.B = [k * d for k, d in zip(self.K, DAMPING_TIME, strict=True)]
        self._pendulum = _swing_pendulum(rig)
        self._mean = self.intent.mean.tolist()
        grid = [self.intent.at(i / TABLE) for i in range(TABLE + 1)]
        #: per joint, per grid point: (q, dq/dz, d²q/dz²)
        self._table = [[(g[0][j], g[1][j], g[2][j]) for g in grid] for j in range(3)]
        #: each leg's gait phase, 0 at its heel strike (the left leg starts half a cycle on)
        self.phases = {"right": START_PHASE, "left": START_PHASE + 0.5}
        self.drift = 0.0
        self.strides = 0
        self.period_log: list[float] = []
        #: per leg (left, right): the two-state memory over that leg's phase bins
        self.memory = [
            AdaptationMemory(prior=np.zeros((BINS, 3)), expect=np.zeros((BINS, 3))) for _ in SIDES
        ]
        self._reset_sums()
        self._down = {side: True for side in SIDES}
        #: per leg: the transition after a clock reset (offset, rate offset, time since)
        self._blend: dict[str, tuple[list[float], list[float], float, float] | None]
        self._blend = dict.fromkeys(SIDES)
        self._h: float | None = None  # the guide's target at the end of the last step
        self.sag = 0.0  # m, the pelvis's height above its target (the walker sees the belt)
        self._h_off = 0.0  # m, the pelvis target's offset after a clock reset (decays)
        self._new_stride(first=True)
        for side in SIDES:  # the legs start at rest: blend from rest into the intent's rates
            rates = self.angles(self.leg_phase(side))[1]
            self._blend[side] = ([0.0, 0.0, 0.0], [-x for x in rates], 0.0, START_BLEND)

    # -- the stride's parameters -------------------------------------------------------------
    def _new_stride(self, first: bool = False) -> None:
        st, rng = self.style, self.rng
        if not first:
            a = math.exp(-self.period / st.drift_time)
            self.drift = a * self.drift + st.pace_drift * math.sqrt(1 - a * a) * rng.normal()
        eps, eta = (0.0, 0.0) if first else (rng.normal(), rng.normal())
        self.period = st.stride_period * math.exp(self.drift) * (1 + st.period_cv * eps)
        self.amplitude = st.amplitude * (1 + st.amplitude_cv * eta)
        self.period_log.append(self.period)
        self.rig.belt_speed = self.pace()

    def pace(self) -> float:
        """Belt speed (m/s) matching this stride: the foot-flat stance foot speed."""
        za, zb = 0.15, 0.45
        xa = [self._ankle_x(z) for z in (za, zb)]
        return (xa[0] - xa[1]) / ((zb - za) * self.period)

    def _ankle_x(self, z: float) -> float:
        q = self.angles(z)[0]
        r = self.rig
        return r.thigh_length * math.sin(q[0]) + r.shank_length * math.sin(q[0] - q[1])

    def angles(self, z: float) -> tuple[list[float], list[float], list[float]]:
        """Intended (hip, knee, ankle) angles (rad), rates (rad/s) and accelerations (rad/s²)
        of a leg at phase z: the intent, and in terminal swing the heel placement
        (:meth:`_landing`)."""
        z = z % 1.0
        T = self.period
        if z < LAND_START:
            q, dq, ddq = self._base(z)
        else:  # numerical derivatives, backward differences (2nd order) from z0 + 2e
            e = LAND_EPS
            zc = max(z, LAND_START + 2 * e)
            q2, q1, q0 = (self._landing(zc - d) for d in (2 * e, e, 0.0))
            q = self._landing(z) if zc != z else q0
            dq = [(3 * c - 4 * b + a) / (2 * e) for a, b, c in zip(q2, q1, q0, strict=True)]
            ddq = [(c - 2 * b + a) / (e * e) for a, b, c in zip(q2, q1, q0, strict=True)]
        return q, [x / T for x in dq], [x / (T * T) for x in ddq]

    def _base(self, z: float) -> tuple[list[float], list[float], list[float]]:
        """The intent (tabulated at ``TABLE`` points, linearly interpolated) with the
        subject's amplitude, ``ANKLE_ZERO`` and the swing's ``CLEARANCE``: angles and their
        first and second derivatives in the phase."""
        tab, n = self._table, TABLE
        z = z % 1.0
        kz = (z + self.style.knee_phase) % 1.0
        out = []
        for j, zz in ((0, z), (1, kz), (2, z)):
            x = zz * n
            i = min(int(x), n - 1)
            f = x - i
            a, b = tab[j][i], tab[j][i + 1]
            out.append([a[k] + f * (b[k] - a[k]) for k in range(3)])
        a = self.amplitude
        mean = self._mean
        q = [mean[j] + a * (out[j][0] - mean[j]) for j in range(3)]
        q[2] += ANKLE_ZERO
        dq = [a * out[j][1] for j in range(3)]
        ddq = [a * out[j][2] for j in range(3)]
        if z > TOE_OFF:  # swing: clearance dorsiflexion (module docstring)
            w = math.pi / (1.0 - TOE_OFF)
            u = w * (z - TOE_OFF)
            q[2] += CLEARANCE * math.sin(u) ** 2
            dq[2] += CLEARANCE * w * math.sin(2 * u)
            ddq[2] += CLEARANCE * 2 * w * w * math.cos(2 * u)
        return q, dq, ddq

    def _lowest(self, q: list[float]) -> tuple[float, float, float]:
        """(ankle x, ankle y, lowest sole point's height below the ankle) of a leg at joint
        angles q, relative to the hip (m)."""
        r = self.rig
        ts = q[0] - q[1]
        ax = r.thigh_length * math.sin(q[0]) + r.shank_length * math.sin(ts)
        ay = -r.thigh_length * math.cos(q[0]) - r.shank_length * math.cos(ts)
        return ax, ay, _sole_drop(r, q[2] + ts)

    def _landing(self, z: float) -> list[float]:
        """Terminal swing (z from ``LAND_START``): the walker places its foot. The ankle
        follows the intent's path forward; its height is set so the sole's lowest point
        (a soft minimum over the sole points) comes down on a cubic (Hermite) from where
        the intent has it at ``LAND_START`` (height and slope) to where the intent has it at
        heel strike (z = 1) with the vertical speed ``LAND_SPEED`` (Winter 1992: heel
        contact at ≈ 0.05-0.2 m/s down) instead of the intent's own descent; the foot at
        the intent's angle to the belt (toe up at contact: heel first); hip and knee from
        the two-link inverse kinematics (knee flexed ≥ 0), the ankle from the foot angle."""
        z0, e = LAND_START, LAND_EPS
        q = self._base(z)[0]
        phi = q[2] + q[0] - q[1]  # foot angle to the belt (toe up > 0)
        # forward: from the intent's path at z0 to its heel-strike point, arriving with the
        # belt's speed (swing-leg retraction: the foot meets the belt at its speed,
        # Seyfarth et al. 2003)
        xa = self._lowest(self._base(z0)[0])[0]
        xs = (self._lowest(self._base(z0 + e)[0])[0] - self._lowest(self._base(z0 - e)[0])[0]) / (
            2 * e
        )
        x1 = self._lowest(self._base(1.0)[0])[0]
        ax = _hermite(z, z0, 1.0, xa, xs, x1, -self.rig.belt_speed * self.period)
        y0 = sum(self._lowest(self._base(z0)[0])[1:])
        s0 = (
            sum(self._lowest(self._base(z0 + e)[0])[1:])
            - sum(self._lowest(self._base(z0 - e)[0])[1:])
        ) / (2 * e)
        y1 = sum(self._lowest(self._base(1.0)[0])[1:])
        # two cubics: down to HOVER above the contact height by LAND_GLIDE, then gliding
        # down to contact at LAND_SPEED, joined with a continuous second derivative (the
        # swing's feed-forward follows these accelerations; a kink is a torque step)
        zg, s1 = LAND_GLIDE, -LAND_SPEED * self.period
        yg = y1 + HOVER
        sg = _c2_slope(z0, zg, 1.0, y0, s0, yg, y1, s1)
        y = _hermite(z, z0, zg, y0, s0, yg, sg) if z < zg else _hermite(z, zg, 1.0, yg, sg, y1, s1)
        # the walker sees the belt: a pelvis below its target lifts the foot as much (faded
        # in over the window, so the reference is continuous at LAND_START)
        v = min(1.0, (z - z0) / (SAG_FADE * (1.0 - z0)))
        ay = y - _sole_drop(self.rig, phi) - min(0.0, self.sag) * v * v * (3 - 2 * v)

        r = self.rig
        l1, l2 = r.thigh_length, r.shank_length
        ck = (ax * ax + ay * ay - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        k = math.acos(min(1.0, max(-1.0, ck)))
        # the knee stays flexed by about KNEE_CONTACT (a soft floor: people land on a
        # slightly flexed knee, ≈ 5°, Perry 1992), away from the straight leg's singularity
        w = KNEE_SOFT
        k = KNEE_CONTACT + w * math.log1p(math.exp((k - KNEE_CONTACT) / w))
        hip = math.atan2(ax, -ay) + math.atan2(l2 * math.sin(k), l1 + l2 * math.cos(k))
        return [hip, k, phi - (hip - k)]

    @property
    def phase(self) -> float:
        """The right leg's phase (its strides are the walker's strides)."""
        return self.phases["right"]

    def leg_phase(self, side: str) -> float:
        return self.phases[side]

    def start_height(self) -> float:
        """Pelvis height (m) to place the rig at: the intent's posture with the stance sole
        pressed ``SINK`` into the belt (about its static compression under the body)."""
        return -self.rig.sole_height(self.posture()) - SINK

    def posture(self) -> dict[str, tuple[float, float, float]]:
        """The intent's posture now, before the foot placement (for placing the rig and the
        pelvis target: the ground of ``_landing``)."""
        return {s: tuple(self._base(self.leg_phase(s))[0]) for s in SIDES}

    # -- every control step --------------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Set the rig's wearer impedance for the next ``dt`` s and advance the phase."""
        r, g = self.rig, 9.81
        pv = r.pelvis
        tgt, rate = r.pelvis_target
        lift = HEIGHT_GAIN * (tgt - pv.position.y) + HEIGHT_DAMPING * (rate - pv.velocity.y)
        w_sup = self.subject.body_mass * g
        lift = min(max(lift, -LIFT_CAP * w_sup), LIFT_CAP * w_sup)
        self.sag = pv.position.y - tgt
        for n, side in enumerate(SIDES):
            z = self.leg_phase(side)
            qi, qdi, qddi = self.reference(side)
            q, qd = r.leg_state(side)
            b = min(int(z * BINS), BINS - 1)
            leg = r.legs[side]
            # the load it feels under the foot (before the first physics step, none is
            # known yet: the walker starts standing on its stance foot, START_PHASE)
            feel = min(1.0, leg.load / 100.0) if r.n_steps else 1.0
            share = _ramp(z) * feel
            f = share * ((self.subject.body_mass - r.leg_mass) * g + lift)
            cop = _cop_along(z) * r.foot_length - r.heel_back
            hip, knee, ankle = r.joint_points(side)
            dx_hip, dx_knee = ankle[0] - hip[0], ankle[0] - knee[0]
            support = (-(dx_hip + cop) * f, (dx_knee + cop) * f, -cop * f)
            grav = self._leg_gravity(side)
            acc = [min(max(a, -ACC_CAP), ACC_CAP) for a in qddi]
            inert = self._swing_inertia(side, qi, qdi, acc)
            felt = (leg.tau_int["hip"], leg.tau_int["knee"], 0.0)
            ff = self._ff[n][b]
            sums = self._sums[n][b]
            self._count[n][b] += 1
            for j, name in enumerate(LEG_JOINTS):
                sums[j] += self.K[j] * (qi[j] - q[j]) + self.B[j] * (qdi[j] - qd[j])
                sums[3 + j] += felt[j]
                bias = (1 - share) * (grav[j] + inert[j]) + support[j] + ff[j]
                r.set_impedance(side, name, self.K[j], self.B[j], qi[j], qdi[j], bias)
        h0 = self._h if self._h is not None else -r.sole_height(self.posture()) - SINK
        ph = self.phases
        # anti-phase coupling of the two legs' clocks (rate COUPLING per s)
        lag = (ph["right"] + 0.5 - ph["left"] + 0.5) % 1.0 - 0.5
        ph["right"] += dt / self.period - 0.5 * COUPLING * dt * lag
        ph["left"] += dt / self.period + 0.5 * COUPLING * dt * lag
        self._h_off *= math.exp(-dt / BLEND_TIME)
        self._h = h1 = -r.sole_height(self.posture()) - SINK + self._h_off
        r.pelvis_target = (h0, (h1 - h0) / dt)
        for side in SIDES:
            b = self._blend[side]
            if b is not None:
                t = b[2] + dt
                self._blend[side] = (b[0], b[1], t, b[3]) if t < BLEND_END * b[3] else None
        strikes = self._heel_strikes()
        if strikes or ph["left"] >= 1.0 or ph["right"] >= 1.0:
            h_before = -r.sole_height(self.posture()) - SINK
        for side in SIDES:
            if ph[side] >= 1.0 or side in strikes:
                old = self.reference(side)
                ph[side] = ph[side] - 1.0 if side not in strikes else 0.0
                if side == "right":
                    self._learn()
                    self.strides += 1
                    self._new_stride()
                self._blend[side] = None
                new = self.reference(side)
                p0 = [a - b for a, b in zip(old[0], new[0], strict=True)]
                v0 = [a - b for a, b in zip(old[1], new[1], strict=True)]
                self._blend[side] = (p0, v0, 0.0, BLEND_TIME)
                # the pelvis target goes on from where it was, too
                self._h_off += h_before - (-r.sole_height(self.posture()) - SINK)
                h_before = -r.sole_height(self.posture()) - SINK

    def reference(self, side: str) -> tuple[list[float], list[float], list[float]]:
        """What leg ``side`` tracks now: the intended angles, rates and accelerations at its
        phase, plus the blend that takes it from the reference it had when its clock was
        reset (heel strike) or wrapped into the new one: a critically damped transition
        (time constant ``BLEND_TIME``) without a step in angle or rate, as a person's limb
        moves on from where it is."""
        q, qd, qdd = self.angles(self.leg_phase(side))
        b = self._blend[side]
        if b is None:
            return q, qd, qdd
        p0, v0, t, tau = b
        e = math.exp(-t / tau)
        for j in range(3):
            a = v0[j] + p0[j] / tau
            q[j] += (p0[j] + a * t) * e
            qd[j] += (a - (p0[j] + a * t) / tau) * e
            qdd[j] += (-2 * a / tau + (p0[j] + a * t) / (tau * tau)) * e
        return q, qd, qdd

    def _heel_strikes(self) -> list[str]:
        """The legs whose foot just came down in late swing (phase resetting: each leg's
        clock re-synchronises to its heel strikes)."""
        out = []
        for side in SIDES:
            load = self.rig.legs[side].load
            if self._down[side]:
                self._down[side] = load > FEEL_UP
            elif load > FEEL_DOWN:
                self._down[side] = True
                if self.leg_phase(side) >= RESET_AFTER:
                    out.append(side)
        return out

    def _reset_sums(self) -> None:
        #: per leg: per bin the summed correction and felt torque (3 joints each), and count
        self._sums = [[[0.0] * 6 for _ in range(BINS)] for _ in SIDES]
        self._count = [[0] * BINS for _ in SIDES]
        self._ff = [(m.prior + m.fast + m.slow).tolist() for m in self.memory]

    def _learn(self) -> None:
        for n, mem in enumerate(self.memory):
            sums = np.array(self._sums[n])
            count = np.array(self._count[n], dtype=float)
            mem.learn(self.subject, self.period / BINS, sums[:, :3], sums[:, 3:], count)
        self._reset_sums()

    def _swing_inertia(
        self, side: str, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
    ) -> tuple[float, float, float]:
        """Hip and knee torques (N m) for the intended accelerations of the swinging leg: a
        double pendulum of thigh and shank + foot (absolute angles θ1 = hip, θ2 = hip − knee),
        M(θ) θ̈ + C(θ, θ̇) without gravity; τ_hip = Q1 + Q2, τ_knee = −Q2."""
        m1, c1, i1, l1, m2, c2, i2 = self._pendulum
        t1, t2 = q[0], q[0] - q[1]
        w1, w2 = qd[0], qd[0] - qd[1]
        a1, a2 = qdd[0], qdd[0] - qdd[1]
        h = m2 * l1 * c2
        cs, sn = math.cos(t1 - t2), math.sin(t1 - t2)
        q1 = (i1 + m1 * c1 * c1 + m2 * l1 * l1) * a1 + h * cs * a2 + h * sn * w2 * w2
        q2 = h * cs * a1 + (i2 + m2 * c2 * c2) * a2 - h * sn * w1 * w1
        return q1 + q2, -q2, 0.0

    def _leg_gravity(self, side: str) -> tuple[float, float, float]:
        """Joint torques (N m) holding the leg's own segments against gravity."""
        r, g = self.rig, 9.81
        L = r.legs[side]
        hx, _ = L.thigh.joint_point()
        kx, _ = L.shank.joint_point()
        ax, _ = L.shank.point(r.shank_length)
        xs = [(s.mass, s.body.position.x) for s in (L.foot, L.shank, L.thigh)]
        if L.exo_thigh is not None:  # the exo links hang on the leg through the cuffs
            xs[1:1] = [(s.mass, s.body.position.x) for s in (L.exo_shank,)]
            xs.append((L.exo_thigh.mass, L.exo_thigh.body.position.x))
        hip = g * sum(m * (x - hx) for m, x in xs)
        knee = -g * sum(m * (x - kx) for m, x in xs[: -2 if L.exo_thigh is not None else -1])
        ankle = g * xs[0][0] * (xs[0][1] - ax)
        return hip, knee, ankle


def _hermite(z: float, za: float, zb: float, ya: float, sa: float, yb: float, sb: float):
    """The cubic through (za, ya) and (zb, yb) with slopes sa and sb there (per unit z)."""
    h = zb - za
    u = (z - za) / h
    return (
        (2 * u**3 - 3 * u**2 + 1) * ya
        + (u**3 - 2 * u**2 + u) * h * sa
        + (-2 * u**3 + 3 * u**2) * yb
        + (u**3 - u**2) * h * sb
    )


def _c2_slope(
    za: float, zg: float, zb: float, ya: float, sa: float, yg: float, yb: float, sb: float
) -> float:
    """The slope at ``zg`` that joins the cubics (za..zg) and (zg..zb) of :func:`_hermite`
    with a continuous second derivative (a C² spline through ya, yg, yb)."""
    h1, h2 = zg - za, zb - zg
    rhs = (6 * (yb - yg) - 2 * h2 * sb) / h2**2 - (6 * (ya - yg) + 2 * h1 * sa) / h1**2
    return rhs / (4 / h1 + 4 / h2)


def _sole_drop(rig: LegRig, phi: float) -> float:
    """Height (m, negative) of the sole's lowest point below the ankle, the foot at ``phi``
    rad to the belt (toe up > 0): a soft minimum over the sole points (``SOFT_MIN`` m),
    smooth in ``phi`` where the lowest point passes from toe to heel."""
    c, si = math.cos(phi), math.sin(phi)
    ys = [si * px + c * py for px, py in rig.sole_points]
    lo = min(ys)
    return lo - SOFT_MIN * math.log(sum(math.exp((lo - y) / SOFT_MIN) for y in ys))


def _cop_along(z: float) -> float:
    """Where the walker expects its centre of pressure (fraction of the foot from the heel):
    heel rocker at strike, rolling to the forefoot by the end of single support."""
    return 0.05 + 0.67 * min(1.0, max(0.0, z / UNLOADING_START))


def _swing_pendulum(rig: LegRig) -> tuple[float, ...]:
    """(m1, c1, I1, L1, m2, c2, I2) of the swinging leg as a double pendulum: the thigh with
    the exo thigh link it wears; shank, foot and the exo shank link lumped (mass, COM distance
    from the proximal joint, inertia about that COM, the drives' reflected inertia included:
    the walker moves what it wears, as a person does after a few strides in the device)."""
    L = rig.legs["left"]
    t, s, f = L.thigh, L.shank, L.foot
    et, es = L.exo_thigh, L.exo_shank
    # link 1: (mass, COM from the hip along the thigh, inertia about its own COM)
    parts1 = [(t.mass, t.com, t.body.moment)]
    fx, fy = L.foot_com  # foot COM from the ankle
    # link 2 parts: (mass, x, y from the knee with the shank straight down, inertia)
    parts2 = [
        (s.mass, 0.0, -s.com, s.body.moment),
        (f.mass, fx, -rig.shank_length + fy, f.body.moment),
    ]
    if et is not None:
        parts1.append((et.mass, et.com, et.body.moment))
        parts2.append((es.mass, 0.0, -es.com, es.body.moment))
    m1 = sum(p[0] for p in parts1)
    c1 = sum(p[0] * p[1] for p in parts1) / m1
    i1 = sum(p[2] + p[0] * (p[1] - c1) ** 2 for p in parts1)
    m2 = sum(p[0] for p in parts2)
    cx = sum(p[0] * p[1] for p in parts2) / m2
    cy = sum(p[0] * p[2] for p in parts2) / m2
    i2 = sum(p[3] + p[0] * ((p[1] - cx) ** 2 + (p[2] - cy) ** 2) for p in parts2)
    return m1, c1, i1, rig.thigh_length, m2, math.hypot(cx, cy), i2
