"""The simulated wearer: a person who tracks a task, relies on help and fights hindrance.

Pieces (docs/models.md sections B, C, D; papers seed 000, 001, 003), one module each:

* ``exokit_sim.limbs`` - ``LimbModel`` and the rigs' limbs (``elbow_limb``, ``arm3_limb``,
  ``knee_limb``): joints, muscles, bodies, gravity load and inertia.
* ``Task`` / ``Reference`` (here) - what the person sees and intends each trial. Factories
  ``elbow_task`` (seed 000 sec. 4.2-4.3), ``arm3_task`` (seed 001 sec. IV-B), ``knee_task``
  (seed 003 sec. 5.2-5.3).
* ``exokit_sim.neuromuscular`` - the plan the controller follows (``PlanTrack``) and the
  internal-model torque along it.
* ``exokit_sim.adaptation`` - the trial-to-trial memory (Smith et al. 2006 two-state model).
* ``exokit_sim.emg_drive`` - the excitation history resampled for the sEMG generator.
* ``Wearer`` (here) - the neuromuscular controller. Per joint, every step:

    tau_ff  feedforward profile over trial time: the internal-model prior (im_gravity x
            gravity + im_inertia x inertia along the plan) plus a fast and a slow adaptive
            state, plus an online command z that integrates the corrective torque (time
            constant fast_time ~0.6 s) and, for effort, leaks the whole descending command
            towards zero (fast_leak ~4 s; Emken et al. 2007 error + effort minimisation), so
            a limb that is supported or assisted enough relaxes;
    tau_fb  delayed feedback scaled by the believed inertia along the plan: long-latency
            proprioceptive PD (60 ms) on plan - sensed state, short-latency velocity reflex
            (25 ms), visual P on displayed reference - cursor (120 ms) (docs/models.md B3);
            between trials the position errors pass a dead band (``rest_tolerance``,
            minimum intervention), so a resting or supported limb is left to drift a little;
    cc      co-contraction (both muscles of a joint): cc_floor (0 by default) + novice extra
            that decays with practice + terms rising with filtered visual error and with
            haptic surprise (felt cuff torque minus the torque learned to be expected at that
            moment, minus a 0.5 s habituating offset, so steady pushes stop surprising and
            irregular ones do not; response to unpredictable forces, docs/models.md B4), in
            trials only (at rest a support's unloading meets the unloading reflex);

  Reciprocal activation: the net command tau_ff + tau_fb goes to the muscle of its sign; the
  antagonist gets cc plus ``coactivation_ratio`` x the agonist's activation (the load-
  proportional antagonist share of a steady contraction), and the agonist adds what offsets
  the antagonist's torque. Signal-dependent motor noise, then activation dynamics, EMD and
  muscle torque (force-length/velocity), plus Selen et al. (2009) intrinsic impedance around
  the plan (short-range stiffness saturating beyond 0.1 rad) and passive joint torque.

  Across trials: the two-state model (``exokit_sim.adaptation``), per point of plan time.
  The co-contraction extra decays by a retention factor and rises with trial error beyond a
  dead-band and with haptic surprise (Franklin et al. 2008 V-rule, symmetric part). The lag
  behind the displayed reference starts at the reaction time, is caught up within a tracking
  trial (sync_time ~1 s) and the starting lag shrinks across trials (anticipation).

The wearer senses only its own joint angles and velocities (proprioception, delayed,
noisy), the cuff torque it feels (delayed, noisy) and the displayed reference. It never sees
exoskeleton commands or learner state. ``activations`` / ``excitations`` are exposed for
tests only; a session must measure muscles through sEMG devices (``emg``).

Angle conventions: see ``exokit_sim.limbs``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any, Literal

import numpy as np

from exokit_models.tasks import (
    Reference,
    Task,
    arm3_task,
    elbow_task,
    knee_task,
    min_jerk,
)
from exokit_sim.adaptation import AdaptationMemory, TrialRecord, fit_internal_model
from exokit_sim.emg_drive import DriveHistory
from exokit_sim.emg_drive import interp_rows as _interp_rows
from exokit_sim.limbs import Body, JointSpec, LimbModel, arm3_limb, elbow_limb, knee_limb
from exokit_sim.muscle import ActivationDynamics, DelayLine, MuscleGroup, force_length_of
from exokit_sim.neuromuscular import PlanTrack, hold_track, internal_model_torque
from exokit_sim.semg import SEMGGenerator, SEMGParams
from exokit_sim.subjects import Subject

__all__ = [
    "Body",
    "JointSpec",
    "LimbModel",
    "Reference",
    "Task",
    "TrialRecord",
    "Wearer",
    "arm3_limb",
    "arm3_task",
    "elbow_limb",
    "elbow_task",
    "knee_limb",
    "knee_task",
    "min_jerk",
]

#: re-exported (the CAN fast-path test checks it against numpy's interp)
interp_rows = _interp_rows


# --------------------------------------------------------------------------------------
# Wearer
# --------------------------------------------------------------------------------------


class Wearer:
    """A simulated person wearing an exoskeleton (see module docstring).

    Call order per control tick: ``step(dt, now, q, qd, interaction_torque)`` (returns net
    human joint torques to apply to the limb), then ``emg(n)`` for the sEMG samples of the
    elapsed interval. ``on_trial_start(index)`` / ``on_trial_end(index)`` at trial
    boundaries (the trial starts at the time of the last ``step``, or ``now`` if given).

    ``interaction_torque`` is the cuff torque the exoskeleton applies to the limb about each
    joint (N m, positive in the joint's positive direction), as the person would feel it.
    ``include_passive`` adds passive joint tissue torque to the returned torque (leave it on
    unless the rig models passive joint properties itself).
    ``external_impedance`` leaves the muscles' intrinsic stiffness/damping (about the plan) out
    of the returned torque; the rig then applies ``impedance`` (K, B, plan angle and velocity
    per joint, updated every step) itself, e.g. implicitly in its physics step (stiff,
    coarse time steps).
    """

    _GRID = 0.005  # s, plan/memory grid
    _NOISE_BLOCK = 8192

    def __init__(
        self,
        subject: Subject,
        limb: LimbModel,
        task: Task,
        rng: np.random.Generator,
        emg_rate: float = 2000.0,
        *,
        include_passive: bool = True,
        external_impedance: bool = False,
        activation_model: Literal["first_order", "degroote"] = "first_order",
        semg_params: Sequence[SEMGParams] | None = None,
        motion_artifact_gain: float = 0.0,
    ) -> None:
        if task.n_joints != limb.n:
            raise ValueError(
                f"Wearer: task {task.name!r} has {task.n_joints} joints but limb {limb.name!r} "
                f"has {limb.n}"
            )
        if emg_rate < 200:
            raise ValueError(f"Wearer emg_rate: expected >= 200 Hz, found {emg_rate}")
        self.subject = s = subject
        self.limb = limb
        self.task = task
        self.n = limb.n
        self.include_passive = include_passive
        self.external_impedance = external_impedance
        #: per joint (K N m/rad, B N m s/rad, plan angle rad, plan velocity rad/s) of the
        #: muscles' intrinsic impedance at the last step (Selen et al. 2009), for a rig that
        #: applies it itself: -K 0.1 tanh((q - q_p)/0.1) - B (qd - qd_p).
        self.impedance: list[tuple[float, ...]] = [(0.0, 0.0, 0.0, 0.0)] * limb.n
        self.muscles: list[str] = list(limb.muscle_names)
        self.joint_names: list[str] = list(limb.joint_names)
        r_noise, r_trial, r_emg, r_elec = rng.spawn(4)
        self._rng_noise = r_noise
        self._rng_trial = r_trial
        self._nz: list[float] = []
        self._nzi = 0
        self.group = MuscleGroup(
            limb.muscles,
            limb.n,
            ActivationDynamics(s.tau_act, s.tau_deact, activation_model),
            emd=s.emd,
            max_delay_samples=1200,
        )
        # Believed inertia (at the first trial's start pose) scales the feedback gains.
        q_start = task.start_pose(0)
        # Feedback gains per unit of believed inertia (the CNS scales them with the limb's
        # configuration-dependent inertia along the plan).
        w, z = s.feedback_bandwidth, s.feedback_damping
        self._kp0 = w * w
        self._kd0 = 2 * z * w
        self._ksl0 = s.short_latency_gain
        self._kv0 = s.visual_bandwidth**2
        self._pairs = limb.pairs
        self._tmax = [
            (limb.muscles[a].max_torque, limb.muscles[b].max_torque) for a, b in limb.pairs
        ]
        self._rho = s.coactivation_ratio
        self._fl_fn = [force_length_of(m) for m in limb.muscles]
        # Internal model scales per joint: gravity, inertia, damping.
        self._theta = np.tile([s.im_gravity, s.im_inertia, 0.0], (self.n, 1))
        self._memory: dict[str, AdaptationMemory] = {}
        self._cc_extra = [s.cc_novice] * self.n
        self._lag_base = s.reaction_time
        # Sensing: delayed, noisy copies of (q, qd, cuff torque).
        self._sense = DelayLine(3 * self.n, 1200, [0.0] * (3 * self.n))
        self._sn = [0.0] * (3 * self.n)  # AR(1) sensory noise states
        self._mn = [0.0] * (2 * len(self.muscles))  # AR(1) motor noise states
        self._z = [0.0] * self.n  # fast adaptive command (N m), feedforward channel
        self._corr = [0.0] * self.n  # last corrective torque: reflex + visual + intrinsic
        self._hab = [0.0] * self.n  # habituated part of the unexpected cuff torque (N m)
        self._expect_prev = [0.0] * self.n
        self._hab_track: object = None
        self._ebar = [0.0] * self.n
        self._sbar = [0.0] * self.n
        self._now: float | None = None
        self._dt_prev = 0.0
        self._noise_coef_dt = -1.0
        self._excitation = [0.0] * len(limb.muscles)  # relaxed: no neural drive
        self._mvc: int | None = None  # muscle cued to contract maximally
        # Trial state
        self._trial: int | None = None
        self._trial_ref: Reference | None = None
        self._trial_t0 = 0.0
        self._acc_l: list[list[float]] = []
        self._felt_l: list[list[float]] = []
        self._cnt_l: list[int] = []
        self._reset_trial_sums()
        self._steps = 0
        self.trial_log: list[TrialRecord] = []
        self._track = self._hold_track(0.0, q_start, q_start)
        # sEMG
        if semg_params is None:
            f = np.exp(r_elec.normal(0.0, 0.15, size=len(self.muscles)))  # electrode placement
            semg_params = [
                SEMGParams(
                    rms_mvc=s.emg_rms_mvc * float(f[i]),
                    gamma=s.emg_gamma,
                    spectral_scale=s.emg_spectral_scale,
                    noise_floor_rms=s.emg_noise_floor,
                    mains_amp=s.emg_mains_amp,
                    mains_h3_amp=0.3 * s.emg_mains_amp,
                    motion_gain=motion_artifact_gain,
                )
                for i in range(len(self.muscles))
            ]
        self.emg_rate = float(emg_rate)
        self._semg = SEMGGenerator(len(self.muscles), self.emg_rate, r_emg, semg_params)
        self._drive = DriveHistory(
            [m.joint for m in limb.muscles],
            self.emg_rate,
            any(p.motion_gain != 0.0 for p in semg_params),
        )

    # ---------------------------------------------------------------- cues
    def cue_mvc(self, muscle: str | None) -> None:
        """Cue a maximal voluntary contraction of ``muscle`` (its neural drive goes to 1 until
        ``cue_mvc(None)``), as an MVC calibration trial asks of a person; the rest of the
        control goes on (the limb meets its stop, the antagonist resists)."""
        if muscle is None:
            self._mvc = None
            return
        if muscle not in self.muscles:
            raise ValueError(
                f"Wearer.cue_mvc muscle: expected one of {self.muscles}, found {muscle!r}"
            )
        self._mvc = self.muscles.index(muscle)

    # ---------------------------------------------------------------- public state
    @property
    def activations(self) -> np.ndarray:
        """Current muscle activations (0..1), for tests only."""
        return np.array(self.group.activation)

    @property
    def excitations(self) -> np.ndarray:
        """Current neural excitations (0..1, what sEMG reflects), for tests only."""
        return np.array(self._excitation)

    @property
    def in_trial(self) -> bool:
        return self._trial is not None

    def summary(self) -> dict[str, Any]:
        """Ground truth a person would not report: per-trial records and learned state."""
        return {
            "subject": self.subject.name,
            "trials": [asdict(r) for r in self.trial_log],
            "internal_model": self._theta.tolist(),
            "cocontraction_extra": list(self._cc_extra),
        }

    # ---------------------------------------------------------------- internals
    def _noise(self, k: int) -> list[float]:
        if self._nzi + k > len(self._nz):
            self._nz = self._rng_noise.standard_normal(self._NOISE_BLOCK).tolist()
            self._nzi = 0
        out = self._nz[self._nzi : self._nzi + k]
        self._nzi += k
        return out

    def _im_ff(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        return internal_model_torque(self.limb, self._theta, q, qd, qdd)

    def _hold_track(self, t0: float, q_from: np.ndarray, q_to: np.ndarray) -> PlanTrack:
        return hold_track(self.limb, self._theta, t0, q_from, q_to, self._GRID, min_jerk)

    def _trial_track(self, t0: float, ref: Reference, lag: float) -> PlanTrack:
        tt = np.arange(0.0, ref.duration + self._GRID / 2, self._GRID)
        q, qd, qdd = ref(tt)
        mem = self._memory.get(ref.key)
        if mem is None:
            mem = AdaptationMemory(self._im_ff(q, qd, qdd), np.zeros_like(q))
            self._memory[ref.key] = mem
        tracking = ref.display == "trajectory"
        s = self.subject
        return PlanTrack(
            t0,
            lag,
            self._GRID,
            q,
            qd,
            qdd,
            mem.ff,
            mem.expect,
            self.limb.inertia(q),
            display=tracking,
            lag_final=min(lag, s.anticipation_min) if tracking else lag,
            sync_time=s.sync_time,
        )

    # ---------------------------------------------------------------- trials
    def on_trial_start(self, index: int, now: float | None = None) -> None:
        """Trial ``index`` of the task begins (at ``now`` or the last step time)."""
        if self._trial is not None:
            self.on_trial_end(self._trial, now)
        t0 = self._now if now is None else now
        t0 = 0.0 if t0 is None else t0
        ref = self.task.reference(index)
        s = self.subject
        jitter = float(self._rng_trial.normal(0.0, s.anticipation_jitter))
        lag = max(0.0, self._lag_base + jitter)
        self._trial = index
        self._trial_ref = ref
        self._trial_t0 = t0
        self._track = self._trial_track(t0, ref, lag)
        # A new movement starts from its planned feedforward (the trial-by-trial memory);
        # the online correction z is within-movement and starts again from zero, so what
        # carries from trial to trial is the two-state memory (Smith et al. 2006).
        self._z = [0.0] * self.n
        m = self._track.m
        self._acc_l = [[0.0] * self.n for _ in range(m)]
        self._felt_l = [[0.0] * self.n for _ in range(m)]
        self._cnt_l = [0] * m
        self._reset_trial_sums()

    def _reset_trial_sums(self) -> None:
        self._err_sq_l = [0.0] * self.n
        self._err_perc_sq_l = [0.0] * self.n
        self._surp_l = [0.0] * self.n
        self._act_l = [0.0] * len(self.muscles)
        self._exc_l = [0.0] * len(self.muscles)
        self._steps = 0

    def on_trial_end(self, index: int, now: float | None = None) -> None:
        """Trial ``index`` ends: learn from it (feedforward, co-contraction, expectation)."""
        if self._trial is None:
            return
        if index != self._trial:
            raise ValueError(
                f"Wearer.on_trial_end index: expected the running trial {self._trial}, "
                f"found {index}"
            )
        s = self.subject
        ref = self._trial_ref
        assert ref is not None
        mem = self._memory[ref.key]
        tr = self._track
        steps = max(self._steps, 1)
        # Two-state trial-by-trial update (Smith, Ghazizadeh & Shadmehr 2006, eq. 2) of the
        # online correction the plan needed (reflex + visual + intrinsic + online command z).
        learned = mem.learn(
            s,
            tr.dt,
            np.asarray(self._acc_l),
            np.asarray(self._felt_l),
            np.asarray(self._cnt_l, dtype=float),
        )
        mean_e = [0.0] * self.n
        if learned is not None:
            last, mean_e = learned
            tt = np.arange(last + 1) * self._GRID
            fit_internal_model(self.limb, self._theta, *ref(tt), mem.ff[: last + 1])
        rms_perc = np.sqrt(np.asarray(self._err_perc_sq_l) / steps)
        surprise = np.asarray(self._surp_l) / steps
        act_mean = np.asarray(self._act_l) / steps
        exc_mean = np.asarray(self._exc_l) / steps
        for j in range(self.n):
            ta = self._tmax[j][0]
            extra = s.cc_retention * self._cc_extra[j]
            extra += s.cc_error_gain * max(0.0, float(rms_perc[j]) - s.cc_error_deadband)
            extra += s.cc_surprise_gain * float(surprise[j]) / ta
            self._cc_extra[j] = min(extra, s.cc_max - s.cc_floor)
        lag_prev = self._lag_base
        self._lag_base = s.anticipation_min + (self._lag_base - s.anticipation_min) * (
            s.anticipation_decay
        )
        self.trial_log.append(
            TrialRecord(
                index=index,
                key=ref.key,
                lag=tr.lag,
                rms_error=np.sqrt(np.asarray(self._err_sq_l) / steps).tolist(),
                mean_activation={m: float(v) for m, v in zip(self.muscles, act_mean, strict=True)},
                mean_excitation={m: float(v) for m, v in zip(self.muscles, exc_mean, strict=True)},
                cocontraction_extra=list(self._cc_extra),
                mean_surprise=surprise.tolist(),
                internal_model=self._theta.tolist(),
                extra={
                    "lag_base_before": lag_prev,
                    "steps": self._steps,
                    "adaptation_fast": mem.fast.mean(axis=0).tolist(),
                    "adaptation_slow": mem.slow.mean(axis=0).tolist(),
                    "online_correction": mean_e,
                },
            )
        )
        t_end = self._now if now is None else now
        t_end = 0.0 if t_end is None else t_end
        i, w = tr.index(max(0.0, t_end - tr.t0 - tr.lag_at(t_end)))
        q_now = np.array([PlanTrack.at(tr.q, i, w, j) for j in range(self.n)])
        nxt = self.task.start_pose(index + 1)
        self._trial = None
        self._trial_ref = None
        self._track = self._hold_track(t_end, q_now, nxt)

    # ---------------------------------------------------------------- control step
    def step(
        self,
        dt: float,
        now: float,
        q: np.ndarray | Sequence[float],
        qd: np.ndarray | Sequence[float],
        interaction_torque: np.ndarray | Sequence[float],
    ) -> np.ndarray:
        """Advance the person by ``dt`` (s) to ``now`` (s) given the limb state q (rad),
        qd (rad/s) and the felt cuff torque (N m); return net human joint torques (N m)."""
        n = self.n
        if not dt > 0:
            raise ValueError(f"Wearer.step dt: expected > 0 s, found {dt}")
        qv, qdv, tiv = _floats(q), _floats(qd), _floats(interaction_torque)
        if len(qv) != n or len(qdv) != n or len(tiv) != n:
            raise ValueError(
                f"Wearer.step: expected q, qd, interaction_torque of length {n}, found "
                f"{len(qv)}, {len(qdv)}, {len(tiv)}"
            )
        if not math.isfinite(sum(qv) + sum(qdv) + sum(tiv)):
            raise ValueError(
                f"Wearer.step: expected finite q, qd, interaction_torque, found {qv}, {qdv}, {tiv}"
            )
        s = self.subject
        nm = len(self.muscles)
        if self._drive.t0 is None:
            self._drive.start(now - dt, self._excitation)
        self._now = now
        if dt != self._noise_coef_dt:
            self._set_dt(dt)
        # --- senses: AR(1)-filtered noise (30 ms), then the delay line
        eps = self._noise(3 * n + 2 * nm)
        sn, a1, a2 = self._sn, self._ar_s, self._ar_s2
        sensed = [0.0] * (3 * n)
        for j in range(n):
            sn[j] = a1 * sn[j] + a2 * eps[j]
            sn[n + j] = a1 * sn[n + j] + a2 * eps[n + j]
            sn[2 * n + j] = a1 * sn[2 * n + j] + a2 * eps[2 * n + j]
            sensed[j] = qv[j] + s.proprio_noise_q * sn[j]
            sensed[n + j] = qdv[j] + s.proprio_noise_qd * sn[n + j]
            sensed[2 * n + j] = tiv[j] + s.haptic_noise * sn[2 * n + j]
        sense = self._sense
        sense.push(now, sensed)
        s_ll = sense.get(now - s.delay_long)
        s_sl = sense.get(now - s.delay_short)
        s_vis = sense.get(now - s.delay_visual)
        tr = self._track
        base = tr.t0 + tr.lag_at(now)
        idx = tr.index
        i_now, w_now = idx(now - base)
        i_ll, w_ll = idx(now - s.delay_long - base)
        i_sl, w_sl = idx(now - s.delay_short - base)
        if tr.show_reference:
            i_vd, w_vd = idx(now - s.delay_visual - tr.t0)  # the displayed reference
        else:
            i_vd, w_vd = idx(now - s.delay_visual - base)
        trq, trqd, trff, trex, trin = tr.q, tr.qd, tr.ff, tr.expect, tr.inertia
        kp0, kd0, ksl0, kv0 = self._kp0, self._kd0, self._ksl0, self._kv0
        in_trial = self._trial is not None
        exc = [0.0] * nm
        qp_now = [0.0] * n
        qdp_now = [0.0] * n
        fb_all = [0.0] * n
        ev_all = [0.0] * n
        sup_all = [0.0] * n
        lp = self._lp_e
        rho = self._rho
        mvc_cue = self._mvc
        fl_fn = self._fl_fn
        mn, am1, am2 = self._mn, self._ar_m, self._ar_m2
        cv, fl0 = s.motor_noise_cv, s.motor_noise_floor
        z, ebar, sbar = self._z, self._ebar, self._sbar
        leak = 1.0 / s.fast_leak
        hab, lph = self._hab, self._lp_h
        switched = tr is not self._hab_track
        self._hab_track = tr
        kfast = 1.0 / s.fast_time
        corr = self._corr
        act_now = self.group.activation
        inv_ga = 1.0 / s.reflex_gain_activation
        tol = s.rest_tolerance
        for j in range(n):
            a0, a1_ = trq[i_now][j], trq[i_now + 1][j]
            qp_now[j] = a0 + w_now * (a1_ - a0)
            a0, a1_ = trqd[i_now][j], trqd[i_now + 1][j]
            qdp_now[j] = a0 + w_now * (a1_ - a0)
            a0, a1_ = trq[i_ll][j], trq[i_ll + 1][j]
            e = a0 + w_ll * (a1_ - a0) - s_ll[j]
            a0, a1_ = trqd[i_ll][j], trqd[i_ll + 1][j]
            ed = a0 + w_ll * (a1_ - a0) - s_ll[n + j]
            a0, a1_ = trqd[i_sl][j], trqd[i_sl + 1][j]
            esl = a0 + w_sl * (a1_ - a0) - s_sl[n + j]
            a0, a1_ = trq[i_vd][j], trq[i_vd + 1][j]
            ev = a0 + w_vd * (a1_ - a0) - s_vis[j]
            if not in_trial and tol > 0.0:
                # posture tolerance at rest (minimum intervention): drift within the band
                # is not corrected, so a supported limb's drive can decay to nothing
                e = e - tol if e > tol else (e + tol if e < -tol else 0.0)
                ev = ev - tol if ev > tol else (ev + tol if ev < -tol else 0.0)
            a0, a1_ = trin[i_now][j], trin[i_now + 1][j]
            # Automatic gain scaling: the stretch reflexes (short- and long-latency) scale
            # with the background activity of the joint's motoneuron pools (Matthews 1986;
            # Pruszynski et al. 2009), so a relaxed, supported limb is not held by reflexes;
            # voluntary (visual) feedback is not scaled.
            ia, ib = self._pairs[j]
            g = (act_now[ia] + act_now[ib]) * inv_ga
            if g > 1.0:
                g = 1.0
            fb = (a0 + w_now * (a1_ - a0)) * (g * (kp0 * e + kd0 * ed + ksl0 * esl) + kv0 * ev)
            a0, a1_ = trff[i_now][j], trff[i_now + 1][j]
            ff_plan = a0 + w_now * (a1_ - a0)
            # Online command: integrates the corrective torque and, for effort, leaks the
            # whole descending command (plan + z) towards zero, so a supported limb relaxes
            # (Emken et al. 2007: error + effort minimisation).
            if mvc_cue is None:  # not while contracting maximally on cue
                z[j] += dt * (kfast * corr[j] - (ff_plan + z[j]) * leak)
            ff = ff_plan + z[j]
            # Haptic surprise: felt cuff torque minus what was expected at this moment and
            # minus a fast (0.5 s) habituating offset, so steady pushes stop surprising
            # while irregular ones keep surprising.
            if in_trial:
                a0, a1_ = trex[i_ll][j], trex[i_ll + 1][j]
                expect = a0 + w_ll * (a1_ - a0)
            else:
                expect = 0.0
            if switched:  # a new plan: keep the surprise continuous across the switch
                hab[j] += self._expect_prev[j] - expect
            self._expect_prev[j] = expect
            dev_h = s_ll[2 * n + j] - expect
            hab[j] += lph * (dev_h - hab[j])
            sup = abs(dev_h - hab[j])
            ebar[j] += lp * (abs(ev) - ebar[j])
            sbar[j] += lp * (sup - sbar[j])
            ta, tb = self._tmax[j]
            fla = fl_fn[ia](s_ll[j])
            fla = (fla if fla > 0.2 else 0.2) * ta  # floored: the inverse never divides by ~0
            flb = fl_fn[ib](s_ll[j])
            flb = (flb if flb > 0.2 else 0.2) * tb
            # The learned co-contraction is part of the task's feedforward (Franklin et al.
            # 2008): applied in trials, not while resting or supported between them. So is
            # the stiffening against haptic surprise: it guards a task against unexpected
            # dynamics; a limb at rest that a support unloads answers with the unloading
            # reflex, a silent period of the agonist 40-60 ms later (Angel, Eppler & Iannone
            # 1965, J Physiol 180:864), not with co-contraction.
            cc = (
                s.cc_floor
                + (
                    self._cc_extra[j] + s.cc_within_surprise_gain * sbar[j] / ta
                    if in_trial
                    else 0.0
                )
                + s.cc_within_error_gain * ebar[j]
            )
            if cc > s.cc_max:
                cc = s.cc_max
            # Reciprocal activation of the net command (feedforward + feedback): the muscle
            # of its sign supplies it, the antagonist gets the co-contraction cc plus a
            # load-proportional share rho of the agonist's activation, and the agonist adds
            # what offsets the antagonist's torque, so the net torque is the command.
            tau_c = ff + fb
            if tau_c >= 0.0:
                ub = cc + rho * tau_c / fla
                ua = (tau_c + ub * flb) / fla
            else:
                ua = cc - rho * tau_c / flb
                ub = (ua * fla - tau_c) / flb
            for mi, u in ((ia, ua), (ib, ub)):
                c = 2 * mi
                k = 3 * n + c
                mn[c] = am1 * mn[c] + am2 * eps[k]
                mn[c + 1] = am1 * mn[c + 1] + am2 * eps[k + 1]
                if u < 0.0:
                    u = 0.0
                u = u * (1.0 + cv * mn[c]) + fl0 * mn[c + 1]
                # a relaxed muscle's neural drive is zero (its sEMG the electrode noise)
                exc[mi] = 1.0 if u > 1.0 else (0.0 if u < 0.0 else u)
            fb_all[j] = fb
            ev_all[j] = ev
            sup_all[j] = sup
        if self._mvc is not None:  # cued maximal voluntary contraction of one muscle
            exc[self._mvc] = 1.0
        self._excitation = exc
        tau, kk, bb = self.group.step(dt, now, exc, qv, qdv)
        out = [0.0] * n
        joints = self.limb.joints
        for j in range(n):
            dev = qv[j] - qp_now[j]
            imp = -kk[j] * 0.1 * math.tanh(dev * 10.0) - bb[j] * (qdv[j] - qdp_now[j])
            fb_all[j] += imp  # corrective torque: reflex + visual + intrinsic
            corr[j] = fb_all[j]
            t = tau[j] if self.external_impedance else tau[j] + imp
            if self.include_passive:
                t += joints[j].passive(qv[j], qdv[j])
            out[j] = t
            self.impedance[j] = (kk[j], bb[j], qp_now[j], qdp_now[j])
        # --- bookkeeping for learning and ground truth
        if in_trial:
            tau_p = now - base
            if 0.0 <= tau_p <= (tr.m - 1) * tr.dt:
                gi = round(tau_p / tr.dt)
                acc, felt = self._acc_l[gi], self._felt_l[gi]
                for j in range(n):
                    acc[j] += fb_all[j] + z[j]
                    felt[j] += sensed[2 * n + j]
                self._cnt_l[gi] += 1
            if tr.show_reference:
                i_d, w_d = idx(now - tr.t0)
            else:
                i_d, w_d = i_now, w_now
            es, eps_, ss = self._err_sq_l, self._err_perc_sq_l, self._surp_l
            for j in range(n):
                a0 = trq[i_d][j]
                err = a0 + w_d * (trq[i_d + 1][j] - a0) - qv[j]
                es[j] += err * err
                eps_[j] += ev_all[j] * ev_all[j]
                ss[j] += sup_all[j]
            act, asum, esum = self.group.activation, self._act_l, self._exc_l
            for i in range(nm):
                asum[i] += act[i]
                esum[i] += exc[i]
            self._steps += 1
        self._drive.record(now, dt, exc, qdv)
        return np.array(out)

    def _set_dt(self, dt: float) -> None:
        s = self.subject
        self._noise_coef_dt = dt
        self._ar_s = math.exp(-dt / 0.03)
        self._ar_s2 = math.sqrt(1 - self._ar_s**2)
        self._ar_m = math.exp(-dt * 2 * math.pi * s.motor_noise_bandwidth)
        self._ar_m2 = math.sqrt(1 - self._ar_m**2)
        self._lp_e = 1 - math.exp(-dt / 0.3)
        self._lp_h = 1 - math.exp(-dt / self.subject.haptic_habituation)

    # ---------------------------------------------------------------- sEMG
    def emg(self, n: int) -> np.ndarray:
        """Next ``n`` raw sEMG samples (n, muscles) in volts at ``emg_rate``.

        Sample k is at time t_start + k / emg_rate, t_start being the state time before the
        first step; the drive is the neural excitation, linearly interpolated between steps
        and held after the last step (request samples for intervals already stepped)."""
        if n < 0:
            raise ValueError(f"Wearer.emg n: expected >= 0, found {n}")
        nm = len(self.muscles)
        if n == 0:
            return np.zeros((0, nm))
        drive, art = self._drive.samples(n, self._excitation)
        return self._semg.generate(drive, art)


def _floats(x: np.ndarray | Sequence[float]) -> list[float]:
    if isinstance(x, np.ndarray):
        return x.astype(float, copy=False).ravel().tolist()
    if isinstance(x, (int, float)):
        return [float(x)]
    return [float(v) for v in x]
