"""Raw surface-EMG synthesis from muscle drive: a motor-unit pool's filtered point process.

Generative model per channel (volts at the amplifier input; docs/models.md C1-C3):

    x = BP[ H_muap * u  +  n  +  m  +  h ]          (band-pass BP applied last, to the sum)
    u_k = sqrt(v_k) g_k,   g_k ~ N(0, 1),   v_k ~ Gamma(shape k(e_k), mean mu_k)

* **Motor-unit pool** (Fuglevand, Winter & Patla, J Neurophysiol 70:2470, 1993; docs/models.md
  C1): ``n_units`` = 120 units, recruitment thresholds RTE_i = exp(ln(30) i / n) (30-fold
  range), discharge rate g_e (E - RTE_i) + 8 Hz (g_e = 1 Hz per excitation unit) capped at
  a peak rate falling from 35 Hz (first unit) to 25 Hz (last), excitation E = drive x E_max
  with E_max = RTE_n + (25 - 8) / g_e (the last unit reaches its peak rate at full drive).
  MUAP amplitude A_i proportional to the unit's twitch force, P_i = exp(ln(100) i / n)
  (Fuglevand 1993: 100-fold twitch range, innervation number proportional to twitch force;
  electrode-depth attenuation is not modelled). Below the first threshold nothing fires.
* **Filtered point process**: the surface signal is the MUAP trains summed,
  sum_i A_i (H_muap * train_i). Treating the trains as Poisson (compound Poisson at rate
  lambda(E) = sum_i FR_i, a simplification of Fuglevand's ISI CV 0.1-0.2), the impulse
  sequence u has cumulants kappa2 = sum_i FR_i A_i^2 / fs, kappa4 = sum_i FR_i A_i^4 / fs
  (Campbell's theorem). u is drawn as a Gaussian scale mixture with gamma-distributed
  variance of the same two cumulants (shape k = 3 kappa2^2 / kappa4), so after the MUAP
  filter the excess kurtosis is kappa4 / kappa2^2 * sum h^4 / (sum h^2)^2: large when few
  units fire (low drive: peaky, super-Gaussian), ~0 when thousands of discharges per
  second overlap (high drive: Gaussian) - Nazarpour et al. (Brain Res Bull 2013, PMID
  23047056): super-Gaussian at low force, tending to Gaussian as force rises.
* **Common drive**: the pool's excitation fluctuates, e_k = d_k (1 + ``drive_cv`` z_k), z a
  unit AR(1) of correlation time ``drive_corr_time`` (the common low-frequency modulation
  of all units' discharge rates, De Luca & Erim, Trends Neurosci 17:299, 1994). Near a
  recruitment step it switches units on and off, so its effect on the amplitude is large at
  low drive and vanishes once every unit fires at its peak rate. drive_cv = 0.2 and
  drive_corr_time = 30 ms are calibrated to the real recordings' 250 ms window kurtosis
  (``../shared/data/emg``; docs/wearer-card.md), not taken from a paper.
* **Amplitude calibration**: the mean-square amplitude follows RMS = RMS_MVC * d**gamma
  (docs/models.md C3) exactly: mu_k = (RMS_MVC d_k^gamma)^2 V(e_k) / Vbar(d_k), V(e) =
  sum_i FR_i(e) A_i^2, Vbar(d) its mean over the common-drive fluctuation (Gauss-Hermite
  quadrature). The pool sets the statistics, the subject's calibration the level.
* ``H_muap`` is the Shwedyk et al. (IEEE TBME 24:417, 1977) PSD S(f) ~ f_h^4 f^2 /
  ((f^2 + f_l^2)(f^2 + f_h^2)^2) (f_l = 60 Hz, f_h = 120 Hz, times ``spectral_scale``), the
  spectrum of a MUAP train, as a digital filter (``shwedyk_sos``).
* ``n`` is the electrode/amplifier noise floor (white; 4 uV RMS after the band-pass: skin-
  electrode noise 1-5 uV RMS, docs/models.md C3; its 100 ms RMS p5 is 3.6 uV against 3.4-4.6 uV
  in the real recordings). At zero drive the signal is this noise only.
* ``m`` is an optional motion artefact: a drive signal (e.g. joint acceleration) low-passed
  below ~15 Hz, scaled by ``motion_gain``.
* ``h`` is mains interference (50 Hz plus its 3rd harmonic, per-channel random phase), off
  unless ``mains_amp`` / ``mains_h3_amp`` are set (a manifest asks for it: ``emg_mains``).
* ``BP`` is the amplifier band-pass (default 20-450 Hz: Butterworth high-pass order 2,
  12 dB/oct, De Luca et al. J Biomech 43:1573, 2010; low-pass order 4). Being last, nothing
  the modulation spreads reaches beyond it (the old generator modulated a band-limited
  carrier: 0.25 % of the power above 450 Hz against 0.066 % in real recordings).

Every filter keeps its state and every random stream is its own Generator spawned from the
one passed in, so generating a signal block by block gives bit-identical samples to
generating it in one call, whatever the block sizes. The drive-independent parts (Gaussian
carrier, common-drive process, noise floor, mains) are made in fixed chunks; the
drive-dependent ones (gamma variances, one MUAP+band-pass filter call) per call, all
channels at once.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from exokit_models.lazy_module import lazy_module
from exokit_models.sos_python import python_kernel

# imported at first use: every sim session imports this module (exokit_sim.worlds), and
# scipy.signal alone costs ≈ 0.7-1 s CPU to import
signal = lazy_module("scipy.signal")
optimize = lazy_module("scipy.optimize")

__all__ = [
    "SEMGGenerator",
    "SEMGParams",
    "median_frequency",
    "motor_unit_pool",
    "shwedyk_psd",
    "shwedyk_sos",
    "spectral_stats",
]


def shwedyk_psd(f: np.ndarray, f_l: float = 60.0, f_h: float = 120.0) -> np.ndarray:
    """Shwedyk et al. (1977) sEMG shaping PSD, unnormalised (f in Hz)."""
    f = np.asarray(f, dtype=float)
    return f_h**4 * f**2 / ((f**2 + f_l**2) * (f**2 + f_h**2) ** 2)


def shwedyk_sos(fs: float, f_l: float = 60.0, f_h: float = 120.0) -> np.ndarray:
    """Digital second-order sections whose squared magnitude follows the Shwedyk PSD.

    The analogue prototype H(s) = w_h^2 s / ((s + w_l)(s + w_h)^2) is mapped by the matched-z
    transform (poles exp(-w/fs), zero at DC) plus one real zero at -c that stands in for the
    two zeros at infinity; c is fitted (minimax of the log-magnitude error over 10 Hz ..
    min(450 Hz, 0.45 fs)). Error: < 0.2 % at 2 kHz, < 7 % at 1 kHz (the bilinear transform
    would lose ~40 % of the power at 400 Hz). Gain: |H|^2 equals the PSD at 100 Hz."""
    if not (fs > 0 and f_l > 0 and 0 < f_h < fs / 2):
        raise ValueError(
            f"shwedyk_sos: expected fs > 0 and 0 < f_l, f_h < fs/2, found {fs}, {f_l}, {f_h}"
        )
    wl = 2 * np.pi * f_l
    wh = 2 * np.pi * f_h
    poles = [np.exp(-wl / fs), np.exp(-wh / fs), np.exp(-wh / fs)]
    f = np.linspace(10.0, min(450.0, 0.45 * fs), 300)
    target = np.log(shwedyk_psd(f, f_l, f_h))

    def log_err(c: float) -> float:
        _, h = signal.sosfreqz(signal.zpk2sos([1.0, -c], poles, 1.0), worN=f, fs=fs)
        r = np.log(np.abs(h) ** 2) - target
        return float(np.max(r) - np.min(r))

    c = optimize.minimize_scalar(log_err, bounds=(-0.95, 0.99), method="bounded").x
    sos = signal.zpk2sos([1.0, -c], poles, 1.0)
    _, h100 = signal.sosfreqz(sos, worN=[100.0], fs=fs)
    sos[0, :3] *= np.sqrt(shwedyk_psd(np.array([100.0]), f_l, f_h)[0]) / np.abs(h100[0])
    return sos


def spectral_stats(
    f: np.ndarray, p: np.ndarray, band: tuple[float, float] = (20.0, 450.0)
) -> dict[str, float]:
    """Median, mean and peak frequency (Hz) of a PSD restricted to ``band``."""
    sel = (f >= band[0]) & (f <= band[1])
    ff, pp = f[sel], p[sel]
    if ff.size < 2 or not np.any(pp > 0):
        raise ValueError(f"spectral_stats: no power in band {band} Hz")
    c = np.cumsum(pp)
    mdf = float(np.interp(c[-1] / 2.0, c, ff))
    mnf = float(np.sum(ff * pp) / np.sum(pp))
    pk = float(ff[np.argmax(pp)])
    return {"median": mdf, "mean": mnf, "peak": pk}


def median_frequency(
    x: np.ndarray, fs: float, band: tuple[float, float] = (20.0, 450.0), nperseg: int = 256
) -> float:
    """Median frequency (Hz) of a signal's Welch PSD within ``band``."""
    f, p = signal.welch(np.asarray(x, dtype=float), fs=fs, nperseg=nperseg)
    return spectral_stats(f, p, band)["median"]


@dataclass(frozen=True)
class SEMGParams:
    """Parameters of one sEMG channel (SI units: V, Hz, s).

    Defaults follow docs/models.md "Suggested default parameters" (sEMG rows) and, for the pool,
    Fuglevand et al. (1993). ``spectral_scale`` multiplies f_l and f_h (a subject/electrode
    factor standing for conduction velocity and tissue filtering; real biceps recordings sit
    below Shwedyk). Mains is off by default (``mains_amp`` = 0).
    """

    rms_mvc: float = 0.5e-3  # V, RMS at maximal drive
    gamma: float = 1.0  # RMS = rms_mvc * drive**gamma
    f_l: float = 60.0  # Hz
    f_h: float = 120.0  # Hz
    spectral_scale: float = 1.0
    band: tuple[float, float] = (20.0, 450.0)  # amplifier band-pass, Hz
    highpass_order: int = 2  # 12 dB/oct (De Luca et al. 2010)
    lowpass_order: int = 4
    noise_floor_rms: float = 4e-6  # V, white electrode/amplifier noise (after band-pass)
    mains_freq: float = 50.0  # Hz
    mains_amp: float = 0.0  # V amplitude of the fundamental (0: no mains)
    mains_h3_amp: float = 0.0  # V amplitude of the 3rd harmonic
    # motor-unit pool (Fuglevand et al. 1993)
    n_units: int = 120
    recruitment_range: float = 30.0  # RTE_n / RTE_1
    min_rate: float = 8.0  # Hz, discharge rate at recruitment
    peak_rate_first: float = 35.0  # Hz
    peak_rate_last: float = 25.0  # Hz
    rate_gain: float = 1.0  # Hz per unit of excitation
    muap_range: float = 100.0  # A_n / A_1 (= twitch-force range P_n / P_1)
    # common drive (calibrated to the recordings' 250 ms kurtosis, see module docstring)
    drive_cv: float = 0.2
    drive_corr_time: float = 0.03  # s
    motion_gain: float = 0.0  # V per unit of artefact drive (0: off)
    motion_cutoff: float = 15.0  # Hz, artefact low-pass

    def validate(self, fs: float) -> None:
        """Raise ValueError naming the offending field."""
        checks = [
            ("rms_mvc", self.rms_mvc >= 0, ">= 0"),
            ("gamma", self.gamma > 0, "> 0"),
            ("f_l", self.f_l > 0, "> 0"),
            ("f_h", self.f_h > 0, "> 0"),
            ("spectral_scale", self.spectral_scale > 0, "> 0"),
            ("band", 0 < self.band[0] < self.band[1], "0 < low < high"),
            ("noise_floor_rms", self.noise_floor_rms >= 0, ">= 0"),
            ("mains_amp", self.mains_amp >= 0, ">= 0"),
            ("mains_h3_amp", self.mains_h3_amp >= 0, ">= 0"),
            ("n_units", self.n_units >= 1, ">= 1"),
            ("recruitment_range", self.recruitment_range >= 1, ">= 1"),
            ("min_rate", self.min_rate > 0, "> 0"),
            ("peak_rate_last", self.peak_rate_last >= self.min_rate, ">= min_rate"),
            ("peak_rate_first", self.peak_rate_first >= self.min_rate, ">= min_rate"),
            ("rate_gain", self.rate_gain > 0, "> 0"),
            ("muap_range", self.muap_range >= 1, ">= 1"),
            ("drive_cv", 0 <= self.drive_cv <= 1, "0..1"),
            ("drive_corr_time", self.drive_corr_time > 0, "> 0"),
            ("mains_freq", 0 < self.mains_freq * 3 < fs / 2, "3rd harmonic below Nyquist"),
        ]
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(
                    f"SEMGParams.{name}: expected {expected}, found {getattr(self, name)!r}"
                )
        if fs < 200:
            raise ValueError(f"SEMGGenerator fs: expected >= 200 Hz, found {fs}")


_E_TOP = 2.0  # tables cover normalised excitation 0..2 (drive 1 plus 5 common-drive SDs)
_N_E = 8193  # table points over 0.._E_TOP (drive resolution 2.4e-4)
_SCALE = (_N_E - 1) / _E_TOP
_LOG_SILENT = -200.0  # log-amplitude of a silent pool's impulses (exp: 1.4e-87)


def motor_unit_pool(p: SEMGParams, e: np.ndarray) -> tuple[np.ndarray, ...]:
    """Pool sums at normalised excitation ``e`` (E / E_max): total discharge rate (Hz),
    sum FR_i A_i^2 and sum FR_i A_i^4 (A_1 = 1), Fuglevand et al. (1993) eqs. for
    thresholds, rate coding and peak rates (see the module docstring)."""
    n = p.n_units
    i = np.arange(1, n + 1)
    rte = np.exp(np.log(p.recruitment_range) * i / n)
    pfr = p.peak_rate_first - (p.peak_rate_first - p.peak_rate_last) * rte / rte[-1]
    e_max = rte[-1] + (p.peak_rate_last - p.min_rate) / p.rate_gain
    amp2 = np.exp(2.0 * np.log(p.muap_range) * (i - 1) / max(n - 1, 1))
    ex = np.asarray(e, dtype=float)[..., None] * e_max
    fr = np.where(ex >= rte, np.minimum(p.rate_gain * (ex - rte) + p.min_rate, pfr), 0.0)
    return fr.sum(-1), (fr * amp2).sum(-1), (fr * amp2 * amp2).sum(-1)


def pool_excess_kurtosis(p: SEMGParams, e: np.ndarray, fs: float) -> np.ndarray:
    """Excess kurtosis of the impulse sequence u at excitation ``e`` (kappa4 / kappa2^2 =
    fs sum FR A^4 / (sum FR A^2)^2, Campbell's theorem); inf where nothing fires."""
    _, v, m4 = motor_unit_pool(p, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(v > 0, fs * m4 / np.maximum(v * v, 1e-300), np.inf)


@lru_cache(maxsize=32)
def _pool_tables(p: SEMGParams, fs: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Log-domain tables over the excitation grid for u = g exp(LQ + S xi + Ld):

    * v ~ mu exp(s xi - s^2 / 2) (lognormal, xi ~ N(0, 1)) with Var(v) / mu^2 = exp(s^2) - 1
      = kappa4 / (3 kappa2^2), i.e. the MUAP trains' second and fourth cumulants;
    * LQ(e) = ln V(e) / 2 - s(e)^2 / 4 and S(e) = s(e) / 2 (-200 / 0 where nothing fires:
      impulses of 1e-87, so a silent muscle's filter state never decays into subnormal
      floats, which are slow to compute with);
    * Ld(d) = ln(1 / Vbar(d)) / 2, Vbar(d) = E_z V(d clip(1 + cv z, 0, 2)) (Gauss-Hermite,
      40 nodes), so E[u^2 | d] = d^(2 gamma) once d^gamma, the RMS and the filter gain are
      added (``SEMGGenerator``: per channel, on the same grid; indices truncate, 2.4e-4)."""
    e = np.linspace(0.0, _E_TOP, _N_E)
    _, v, m4 = motor_unit_pool(p, e)
    on = v > 0
    s2 = np.zeros_like(v)
    s2[on] = np.log1p(fs * m4[on] / (3.0 * v[on] * v[on]))
    lq = np.full_like(v, _LOG_SILENT)  # nothing fires: exp -> 1e-87, not 0 (see below)
    lq[on] = 0.5 * np.log(v[on]) - 0.25 * s2[on]
    zq, wq = np.polynomial.hermite_e.hermegauss(40)
    wq = wq / wq.sum()
    ed = e[:, None] * np.clip(1.0 + p.drive_cv * zq[None, :], 0.0, 2.0)
    vbar = (np.interp(ed, e, v) * wq).sum(-1)
    ld = np.full_like(v, 0.0)
    ld[vbar > 0] = -0.5 * np.log(vbar[vbar > 0])
    return lq, 0.5 * np.sqrt(s2), ld


def _public_sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> None:
    """x (signals, samples) filtered in place, zi (signals, sections, 2) updated, through
    scipy's public ``sosfilt`` (the same C recursion as exokit's compiled kernel)."""
    y, z = signal.sosfilt(sos, x, axis=-1, zi=np.moveaxis(zi, 1, 0))
    x[...] = y
    zi[...] = np.moveaxis(z, 0, 1)


#: Largest sections x samples x channels the numpy path filters in plain Python (about
#: what the public ``sosfilt``'s per-call checks cost); larger blocks go to ``sosfilt``.
SMALL_WORK = 64


def _numpy_sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> None:
    """The numpy path's MUAP filter: the plain-Python recursion for small blocks, the public
    ``sosfilt`` for large ones (the same doubles either way)."""
    if sos.shape[0] * x.size <= SMALL_WORK:
        python_kernel(sos, x, zi)
    else:
        _public_sosfilt(sos, x, zi)


def _kernels() -> tuple | None:
    """(log_amplitudes, muap_filtered, sosfilt_inplace), compiled, or None without numba."""
    try:
        from exokit_models.sos_kernel import sosfilt_inplace
        from exokit_sim.semg_kernel import log_amplitudes, muap_filtered
    except ImportError:  # numba not installed: the numpy path with the public sosfilt
        return None
    return log_amplitudes, muap_filtered, sosfilt_inplace


class _Channel:
    """Drive-independent state of one channel: noise filters, random streams, phase."""

    def __init__(self, p: SEMGParams, fs: float, rng: np.random.Generator) -> None:
        p.validate(fs)
        self.p = p
        self.fs = fs
        self.rng_g, self.rng_xi, self.rng_z, self.rng_n, self.rng_phase = rng.spawn(5)
        shape_sos = shwedyk_sos(fs, p.f_l * p.spectral_scale, p.f_h * p.spectral_scale)
        hi = min(p.band[1], 0.45 * fs)
        bp = np.vstack(
            [
                signal.butter(p.highpass_order, p.band[0], "highpass", fs=fs, output="sos"),
                signal.butter(p.lowpass_order, hi, "lowpass", fs=fs, output="sos"),
            ]
        )
        #: MUAP shaping then band-pass: the drive-modulated impulses' whole filter path
        self.sos_s = np.vstack([shape_sos, bp])
        self.sos_n = bp
        self.sos_m = np.vstack(
            [signal.butter(2, p.motion_cutoff, "lowpass", fs=fs, output="sos"), bp]
        )
        self.g_s = 1.0 / _noise_gain(self.sos_s, fs)  # unit output variance per unit E[v]
        self.g_n = p.noise_floor_rms / _noise_gain(self.sos_n, fs)
        self.zi_n = np.zeros((self.sos_n.shape[0], 2))
        self.zi_m = np.zeros((self.sos_m.shape[0], 2))
        self.phi = float(np.exp(-1.0 / (fs * p.drive_corr_time)))
        self.z_prev = float(self.rng_z.standard_normal())
        ph = self.rng_phase.uniform(0.0, 2 * np.pi, size=2)
        self.ph1, self.ph3 = float(ph[0]), float(ph[1])
        self.mains = p.mains_amp > 0 or p.mains_h3_amp > 0
        self.k = 0  # samples produced
        # Warm the noise filter so the first samples are stationary (deterministic).
        _, self.zi_n = signal.sosfilt(
            self.sos_n, self.rng_n.standard_normal(int(0.25 * fs)) * self.g_n, zi=self.zi_n
        )

    def chunk(self, n: int) -> np.ndarray:
        """Drive-independent parts of the next ``n`` samples: rows g (carrier), xi (variance
        draw), w = clip(1 + cv z, 0, 2) x grid scale (common-drive factor), floor (V)."""
        p = self.p
        g = self.rng_g.standard_normal(n)
        xi = self.rng_xi.standard_normal(n)
        e = self.rng_z.standard_normal(n) * np.sqrt(1.0 - self.phi**2)
        zz, _ = signal.lfilter([1.0], [1.0, -self.phi], e, zi=[self.phi * self.z_prev])
        self.z_prev = float(zz[-1])
        w = np.clip(1.0 + p.drive_cv * zz, 0.0, 2.0) * _SCALE  # grid units: e <= _E_TOP
        floor = self.rng_n.standard_normal(n) * self.g_n
        if self.mains:
            t = (self.k + np.arange(n)) / self.fs
            om = 2 * np.pi * p.mains_freq
            floor += p.mains_amp * np.sin(om * t + self.ph1)
            floor += p.mains_h3_amp * np.sin(3 * om * t + self.ph3)
        floor, self.zi_n = signal.sosfilt(self.sos_n, floor, zi=self.zi_n)
        self.k += n
        return np.stack([g, xi, w, floor])

    def artefact(self, a: np.ndarray) -> np.ndarray:
        """Band-limited motion artefact (V) for drive ``a``; streams its filter state."""
        mm, self.zi_m = signal.sosfilt(self.sos_m, a, zi=self.zi_m)
        return self.p.motion_gain * mm


def _noise_gain(sos: np.ndarray, fs: float) -> float:
    """RMS output of ``sos`` for unit-variance white input (sqrt of the impulse energy)."""
    n = int(4 * fs)
    imp = np.zeros(n)
    imp[0] = 1.0
    h = signal.sosfilt(sos, imp)
    return float(np.sqrt(np.sum(h**2)))


class SEMGGenerator:
    """Streaming multi-channel raw sEMG generator (volts).

    ``params`` is one SEMGParams for all channels or one per channel. ``rng`` is consumed
    only at construction (to spawn per-channel streams), so the output is a pure function
    of its seed, the parameters and the drive. The drive-independent parts are produced in
    fixed chunks of ``chunk`` samples and consumed as requested, which keeps per-call cost
    low for the small blocks a 1 kHz tick asks for, and keeps block-wise output identical to
    whole-signal output. ``compiled``: the block path (``_choose``; the output is the same
    either way): True the numba kernels, False numpy, None (default) numba when a part of
    the session has already loaded it.
    """

    def __init__(
        self,
        n_channels: int,
        fs: float,
        rng: np.random.Generator,
        params: SEMGParams | Sequence[SEMGParams] = SEMGParams(),
        chunk: int = 512,
        compiled: bool | None = None,
    ) -> None:
        if n_channels < 1:
            raise ValueError(f"SEMGGenerator n_channels: expected >= 1, found {n_channels}")
        if isinstance(params, SEMGParams):
            plist = [params] * n_channels
        else:
            plist = list(params)
            if len(plist) != n_channels:
                raise ValueError(
                    f"SEMGGenerator params: expected {n_channels} SEMGParams, found {len(plist)}"
                )
        if chunk < 1:
            raise ValueError(f"SEMGGenerator chunk: expected >= 1, found {chunk}")
        self.fs = float(fs)
        self.n_channels = n_channels
        self.params = tuple(plist)
        rngs = rng.spawn(n_channels)
        self._ch = [_Channel(p, self.fs, r) for p, r in zip(plist, rngs, strict=True)]
        self._chunk = int(chunk)
        self._buf = np.zeros((4, 0, n_channels))
        self._pos = 0
        self._produced = 0
        self._gamma = np.array([p.gamma for p in plist])
        self._cols = np.arange(n_channels)
        tabs = [_pool_tables(p, self.fs) for p in plist]
        #: (points, channels, 2): LQ(e), S(e); (points, channels): Ld(d) + gamma ln d +
        #: ln(RMS_MVC g_s), so u = g exp(LQ + S xi + Ld) carries RMS_MVC d^gamma
        self._tab_e = np.stack([np.stack(t[:2], axis=-1) for t in tabs], axis=1)
        grid = np.linspace(0.0, _E_TOP, _N_E)[:, None]
        with np.errstate(divide="ignore"):
            gain = np.log([p.rms_mvc * ch.g_s for p, ch in zip(plist, self._ch, strict=True)])
            tab_d = np.stack([t[2] for t in tabs], axis=1) + gain + self._gamma * np.log(grid)
        self._tab_d = np.maximum(tab_d, _LOG_SILENT)  # zero drive: 1e-87 too
        # one MUAP + band-pass filter call for all channels when they share it
        sos = [ch.sos_s for ch in self._ch]
        self._shared_sos = all(s.shape == sos[0].shape and np.array_equal(s, sos[0]) for s in sos)
        self._zi_s = np.zeros((n_channels, sos[0].shape[0], 2))
        if not self._shared_sos:
            self._zi_s = [np.zeros((1, s.shape[0], 2)) for s in sos]
        self._motion = any(p.motion_gain != 0.0 for p in plist)
        self.compiled = compiled
        self._kernels: tuple | None = None
        self._sosfilt = _numpy_sosfilt
        self._chosen = False

    def _choose(self) -> None:
        """Pick the block path at the first block (bit-identical either way): compiled when
        ``compiled`` is True, or None and numba is already loaded (by a filter of the
        session), so a session that does not load numba for anything else starts without
        it; else numpy with the plain-Python recursion or the public ``sosfilt``."""
        self._chosen = True
        want = self.compiled if self.compiled is not None else "numba" in sys.modules
        k = _kernels() if want else None
        if k is None and self.compiled:
            raise RuntimeError("SEMGGenerator(compiled=True) needs numba (the `fast` extra)")
        self._kernels = k
        if k is not None:
            self._sosfilt = k[2]

    @property
    def samples(self) -> int:
        """Samples delivered so far per channel."""
        return self._produced

    def _take(self, n: int) -> np.ndarray:
        parts = []
        while n > 0:
            if self._pos >= self._buf.shape[1]:
                self._buf = np.stack([ch.chunk(self._chunk) for ch in self._ch], axis=-1)
                self._pos = 0
            m = min(n, self._buf.shape[1] - self._pos)
            parts.append(self._buf[:, self._pos : self._pos + m, :])
            self._pos += m
            n -= m
        if len(parts) == 1:
            return parts[0]
        if not parts:
            return np.zeros((4, 0, self.n_channels))
        return np.concatenate(parts, axis=1)

    def generate(self, drive: np.ndarray, artefact: np.ndarray | None = None) -> np.ndarray:
        """Next ``len(drive)`` samples, shape (n, channels), from drive (n, channels) in 0..1.

        ``artefact`` (n, channels), optional: motion-artefact drive (arbitrary units, scaled
        by ``motion_gain``), e.g. joint acceleration in rad/s^2.
        """
        d = np.asarray(drive, dtype=float)
        if d.ndim == 1 and self.n_channels == 1:
            d = d[:, None]
        if d.ndim != 2 or d.shape[1] != self.n_channels:
            raise ValueError(
                f"SEMGGenerator.generate drive: expected shape (n, {self.n_channels}), "
                f"found {d.shape}"
            )
        if not np.isfinite(d).all():
            raise ValueError("SEMGGenerator.generate drive: expected finite values, found NaN/inf")
        d = np.minimum(np.maximum(d, 0.0), 1.0)  # = np.clip(d, 0, 1) without its wrapper
        if not self._chosen:
            self._choose()
        n = d.shape[0]
        if n == 0:  # nothing to draw (and scipy's public sosfilt refuses empty blocks)
            return np.zeros((0, self.n_channels))
        g, xi, w, floor = self._take(n)
        # pool excitation with its common-drive fluctuation (grid index, truncated), then
        # u = g sqrt(v): the MUAP trains' impulses, RMS_MVC d^gamma on average
        k = self._kernels
        if k is not None and self._shared_sos:  # the same operations, compiled
            arg = np.empty((self.n_channels, n))
            k[0](self._tab_e, self._tab_d, d, w, xi, _SCALE, arg)
            amp = np.exp(arg)  # numpy's exp, as the numpy path (module semg_kernel)
            x = np.empty((n, self.n_channels))
            k[1](g, amp, self._ch[0].sos_s, self._zi_s, floor, x)
        else:
            t = self._tab_e[(d * w).astype(np.intp), self._cols]  # w in grid units, <= 2
            ld = self._tab_d[(d * _SCALE).astype(np.intp), self._cols]
            u = g * np.exp(t[..., 0] + t[..., 1] * xi + ld)
            y = np.ascontiguousarray(u.T)  # (channels, n) for the in-place kernel
            if self._shared_sos:
                self._sosfilt(self._ch[0].sos_s, y, self._zi_s)
            else:
                for i, ch in enumerate(self._ch):
                    self._sosfilt(ch.sos_s, y[i : i + 1], self._zi_s[i])
            y = y.T
            x = y + floor
        if artefact is not None and self._motion:
            art = np.asarray(artefact, dtype=float).reshape(d.shape)
            for i, ch in enumerate(self._ch):
                if ch.p.motion_gain != 0.0:
                    x[:, i] += ch.artefact(art[:, i])
        self._produced += n
        return x
