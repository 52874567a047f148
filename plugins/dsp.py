"""Streaming DSP with state: filters that see a signal block by block.

Every filter here has ``process(block) -> block`` and ``reset()``. A block is an array of
shape ``(n,)`` (n samples of a scalar signal) or ``(n, *shape)`` (n samples of a vector
signal, filtered channel by channel); ``n`` may be 0. Feeding a signal in blocks of any
sizes gives the same output as feeding it whole (to rounding, < 1e-12), because all the
state a filter needs between samples is carried between calls. This module needs only
numpy and scipy (and numba, if installed, for speed); ``exokit_plugins.filters`` wraps
these classes as exokit components.

Initial state ("init"):

* ``"zero"``: the filter starts at rest, as if the input had been 0 forever.
* ``"first"``: the filter starts in steady state for a constant input equal to the first
  sample (``scipy.signal.sosfilt_zi`` scaled by it), as if the signal had always been
  there. A low-pass then starts at the signal's level instead of ramping up from 0 (an
  angle of 1.2 rad does not read 0 for the first 100 ms), and a high-/band-pass or notch
  outputs ~0 from the first sample instead of ringing on the step from 0 to a DC offset
  (raw 12-bit EMG sits at ~2048 counts).

Defaults: Butterworth low/high/band-pass and notch use ``"first"`` (for those reasons);
the EMG envelope uses ``"zero"`` (a resting muscle's envelope is 0, and one rectified noise
sample is no estimate of the envelope's level).

Delays are documented per filter (``group_delay(f)`` in s): causal filters lag.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from exokit import compiled
from exokit_models.sos_python import python_kernel
from exokit_plugins.filter_design import design

Init = Literal["zero", "first"]

__all__ = [
    "ButterBandpass",
    "ButterHighpass",
    "ButterLowpass",
    "Cascade",
    "Differentiator",
    "Envelope",
    "MovingRms",
    "MvcNormalize",
    "Notch",
    "Offset",
    "Rectifier",
    "SosFilter",
    "ZeroOrderHold",
]


# --------------------------------------------------------------------------------------
# scipy.signal costs ~1.5 s CPU to import, so it is imported only where it is needed: a
# filter's design (butter, iirnotch, sosfilt_zi ...) comes from ``filter_design.design``,
# remembered on disk between runs (a warm start imports no scipy.signal at all); the
# analysis methods (frequency_response, group_delay) import it when called.


def _signal() -> Any:  # the scipy.signal module
    import scipy.signal

    return scipy.signal


# The SOS kernels. scipy.signal.sosfilt spends ~25 us per call validating and reshaping
# its arguments, which is most of the cost for a 4-sample block. exokit's own compiled
# kernel (``exokit_plugins.sos_kernel``, numba) does the same arithmetic in place on x of
# shape (m, n) and zi of shape (m, sections, 2). Without numba the public sosfilt with
# ``zi`` runs instead (same numbers, slower). The compiled kernel is chosen, and compiled
# or loaded from numba's cache, when the first SosFilter that needs it is built, not at
# import. A small filter fed short blocks (sections x samples per step <= SMALL_WORK, e.g.
# the quickstart's 2nd-order low-pass fed one sample a step) runs a plain-Python
# recursion instead while numba is not loaded: it costs a few microseconds a step, as the
# compiled call does, and spares numba's import and dispatcher start (≈0.7 s CPU).
# All three do the same float64 operations in the same order (direct form II transposed,
# sections in cascade), so their outputs are identical bit for bit (tests/test_dsp_kernels.py).

#: Largest sections x samples-per-step run by the plain-Python recursion (see above).
SMALL_WORK = 4
#: ... and while the process does not want the compiled kernels (``exokit.compiled``:
#: a session too short to win numba's ≈ 0.45 s load back, or ``EXOKIT_COMPILED=0``), up to
#: this much (the elbow's 8th-order band-pass fed 4 samples a step is 16: ≈ 10 µs a step in
#: Python, ≈ 1 µs compiled).
PLAIN_WORK = 64


def _public_kernel(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> None:
    y, zf = _signal().sosfilt(sos, x, axis=-1, zi=np.moveaxis(zi, 0, 1))
    x[...] = y
    zi[...] = np.moveaxis(zf, 1, 0)


_KERNEL: Any = None  # the chosen compiled (or public) kernel, once a filter needed one
KERNEL_NAME = ""  # "numba" or "scipy.signal.sosfilt", once chosen


def sos_kernel() -> Any:  # (sos, x, zi) -> None, in place
    """The SOS kernel for large work: numba's if numba imports, else the public sosfilt."""
    global _KERNEL, KERNEL_NAME
    if _KERNEL is None and compiled.forbidden():  # EXOKIT_COMPILED=0: never numba
        return _public_kernel
    if _KERNEL is None:
        try:
            from exokit_plugins.sos_kernel import sosfilt_inplace
        except ImportError:  # numba not installed: the public (slower) path
            _KERNEL, KERNEL_NAME = _public_kernel, "scipy.signal.sosfilt"
        else:
            sosfilt_inplace(np.zeros((1, 6)), np.zeros((1, 1)), np.zeros((1, 1, 2)))  # load
            _KERNEL, KERNEL_NAME = sosfilt_inplace, "numba"
    return _KERNEL


def kernel_for(sections: int, block: int | None) -> tuple[Any, str]:
    """(kernel, name) for a filter of ``sections`` fed ``block`` samples a step (None:
    unknown): the plain-Python recursion for small work while no compiled kernel is
    loaded (up to ``PLAIN_WORK`` while the compiled kernels are not wanted), else
    ``sos_kernel()``."""
    if block is not None and _KERNEL is None:
        work = sections * block
        if work <= SMALL_WORK or (work <= PLAIN_WORK and not compiled.wanted()):
            return python_kernel, "python"
    kernel = sos_kernel()
    return kernel, KERNEL_NAME if kernel is _KERNEL else "scipy.signal.sosfilt"


def _as_block(block: np.ndarray | Sequence[float]) -> np.ndarray:
    x = np.asarray(block, dtype=np.float64)
    if x.ndim == 0:
        raise ValueError("a block must have at least one axis (samples), found a scalar")
    return x


def _check_fs(fs: float) -> float:
    fs = float(fs)
    if not (math.isfinite(fs) and fs > 0):
        raise ValueError(f"sample rate must be a positive number of Hz, found {fs}")
    return fs


def check_frequency(key: str, value: float, fs: float) -> None:
    """Raise ValueError unless 0 < ``value`` < fs/2 (the Nyquist frequency)."""
    nyq = fs / 2.0
    if not (value > 0 and value < nyq):
        raise ValueError(
            f"{key} {value:g} Hz must lie between 0 and the Nyquist frequency "
            f"{nyq:g} Hz of a {fs:g} Hz signal"
        )


class _ShapeGuard:
    """Remembers the per-sample shape of the first block and rejects a different one."""

    _shape: tuple[int, ...] | None

    def _check_shape(self, x: np.ndarray) -> None:
        shape = x.shape[1:]
        if self._shape is None:
            self._shape = shape
        elif shape != self._shape:
            raise ValueError(
                f"{type(self).__name__}: block samples have shape {shape}, but this "
                f"filter was started on samples of shape {self._shape} (reset() first)"
            )


# --------------------------------------------------------------------------------------


class SosFilter(_ShapeGuard):
    """A linear IIR filter given as second-order sections, run with carried state.

    Direct form II transposed per section (as ``scipy.signal.sosfilt``); the state is one
    (sections, 2) array per channel. ``init`` is ``"zero"`` or ``"first"`` (module doc).
    ``block``: how many samples a step usually brings (None: unknown), which picks the
    kernel (``kernel_for``; ``kernel_name`` says which); every kernel gives the same numbers.
    """

    #: same output to the last bit however the input is cut into blocks (a replay
    #: may filter a whole recording in one call: ``exokit.filters.StreamFilter.replayable``)
    block_exact: ClassVar[bool] = True

    def __init__(
        self, sos: np.ndarray, fs: float, init: Init = "zero", block: int | None = None
    ) -> None:
        sos = np.ascontiguousarray(np.asarray(sos, dtype=np.float64))
        if sos.ndim != 2 or sos.shape[1] != 6 or sos.shape[0] < 1:
            raise ValueError(f"sos must have shape (sections, 6), found {sos.shape}")
        if init not in ("zero", "first"):
            raise ValueError(f"init must be 'zero' or 'first', found {init!r}")
        self.sos = sos
        self.fs = _check_fs(fs)
        self.init: Init = init
        self._zi_unit = design("sosfilt_zi", sos) if init == "first" else None
        self._z: np.ndarray | None = None
        self._shape = None
        self._kernel, self.kernel_name = kernel_for(sos.shape[0], block)

    def reset(self) -> None:
        """Forget all state: the next sample starts the filter again per ``init``."""
        self._z = None
        self._shape = None

    def process(self, block: np.ndarray) -> np.ndarray:
        """Filter a block (n, *shape) -> (n, *shape), continuing from the last call."""
        x = _as_block(block)
        n = x.shape[0]
        if n == 0:
            return x.copy()
        if self._z is None:
            self._check_shape(x)
            m = x[0].size
            x0 = x[0].reshape(m)
            if self._zi_unit is None:
                self._z = np.zeros((m, self.sos.shape[0], 2))
            else:
                self._z = x0[:, None, None] * self._zi_unit[None]
        elif x.shape[1:] != self._shape:
            self._check_shape(x)  # raises
        if x.ndim == 1:  # the common scalar case, without transposes
            xt = x.reshape(1, n).copy()
            self._kernel(self.sos, xt, self._z)
            return xt.reshape(n)
        xt = x.reshape(n, -1).T.copy()  # (channels, n), C order; filtered in place
        self._kernel(self.sos, xt, self._z)
        return xt.T.reshape(x.shape)

    def frequency_response(self, f: np.ndarray | float) -> np.ndarray:
        """Complex response H at frequencies ``f`` (Hz)."""
        _, h = _signal().sosfreqz(self.sos, worN=np.atleast_1d(np.asarray(f, float)), fs=self.fs)
        return h

    def group_delay(self, f: float = 0.0) -> float:
        """Group delay (s) at frequency ``f`` (Hz): how long a narrow-band feature lags."""
        total = 0.0
        for sec in self.sos:
            _, gd = _signal().group_delay((sec[:3], sec[3:]), w=[float(f)], fs=self.fs)
            total += float(gd[0])
        return total / self.fs


class _ButterSingle(SosFilter):
    """Butterworth filter of ``order`` at one ``cutoff`` Hz (-3 dB there), of the subclass's
    ``btype``. Init "first"."""

    btype: ClassVar[str]

    def __init__(
        self,
        cutoff: float,
        fs: float,
        order: int = 2,
        init: Init = "first",
        block: int | None = None,
    ) -> None:
        fs = _check_fs(fs)
        check_frequency("cutoff", cutoff, fs)
        self.cutoff, self.order = float(cutoff), int(order)
        sos = design("butter", order, cutoff, btype=self.btype, fs=fs, output="sos")
        super().__init__(sos, fs, init, block)


class ButterLowpass(_ButterSingle):
    """Butterworth low-pass of ``order`` at ``cutoff`` Hz (-3 dB there). Init "first"."""

    btype = "lowpass"


class ButterHighpass(_ButterSingle):
    """Butterworth high-pass of ``order`` at ``cutoff`` Hz (-3 dB there). Init "first"."""

    btype = "highpass"


class ButterBandpass(SosFilter):
    """Butterworth band-pass between ``low`` and ``high`` Hz (-3 dB at both edges).

    As in ``scipy.signal.butter``, ``order`` is per edge: the filter has order 2*order.
    Init "first" (its output starts at ~0 even on a large DC offset).
    """

    def __init__(
        self,
        low: float,
        high: float,
        fs: float,
        order: int = 4,
        init: Init = "first",
        block: int | None = None,
    ) -> None:
        fs = _check_fs(fs)
        check_frequency("low", low, fs)
        check_frequency("high", high, fs)
        if not low < high:
            raise ValueError(f"band-pass low edge {low:g} Hz must be below high edge {high:g} Hz")
        self.low, self.high, self.order = float(low), float(high), int(order)
        sos = design("butter", order, [low, high], btype="bandpass", fs=fs, output="sos")
        super().__init__(sos, fs, init, block)


class Notch(SosFilter):
    """Second-order IIR notch (``scipy.signal.iirnotch``) at ``freq`` Hz and harmonics.

    ``quality`` Q = freq / bandwidth (-3 dB). ``harmonics`` = how many of freq, 2 freq, ...
    to notch; every harmonic gets the fundamental's -3 dB bandwidth (freq/Q, i.e. Q_k = k Q),
    because mains interference is equally narrow at each harmonic. Every notched frequency
    must be below Nyquist. Init "first" (the notch passes DC, so it starts on the level).
    """

    def __init__(
        self,
        fs: float,
        freq: float = 50.0,
        quality: float = 30.0,
        harmonics: int = 1,
        init: Init = "first",
        block: int | None = None,
    ) -> None:
        fs = _check_fs(fs)
        if harmonics < 1:
            raise ValueError(f"harmonics must be >= 1, found {harmonics}")
        if not quality > 0:
            raise ValueError(f"quality must be > 0, found {quality}")
        secs = []
        for k in range(1, int(harmonics) + 1):
            check_frequency("freq" if k == 1 else f"harmonic {k} of freq", k * freq, fs)
            b, a = design("iirnotch", k * freq, k * quality, fs=fs)
            secs.append(design("tf2sos", b, a))
        self.freq, self.quality, self.harmonics = float(freq), float(quality), int(harmonics)
        super().__init__(np.vstack(secs), fs, init, block)


class Rectifier:
    """Full-wave (|x|) or half-wave (max(x, 0)) rectifier; stateless."""

    #: same output to the last bit however the input is cut into blocks (a replay
    #: may filter a whole recording in one call: ``exokit.filters.StreamFilter.replayable``)
    block_exact: ClassVar[bool] = True

    def __init__(self, mode: Literal["full", "half"] = "full") -> None:
        if mode not in ("full", "half"):
            raise ValueError(f"mode must be 'full' or 'half', found {mode!r}")
        self.mode = mode

    def reset(self) -> None:
        """Nothing to forget."""

    def process(self, block: np.ndarray) -> np.ndarray:
        x = _as_block(block)
        return np.abs(x) if self.mode == "full" else np.maximum(x, 0.0)


class Envelope:
    """Linear envelope: full-wave rectification then a Butterworth low-pass.

    Seed 000 uses 2.0 Hz, 2nd order (EMG at 250 Hz); seed 001 uses 8 Hz, 2nd order (1 kHz).
    Init "zero" (module doc). The 2nd-order Butterworth impulse response has a small
    negative lobe, so the envelope can dip slightly below 0 just after a burst.
    Delay: ``group_delay()`` (s), e.g. 0.113 s for 2 Hz / 2nd order.
    """

    #: same output to the last bit however the input is cut into blocks (a replay
    #: may filter a whole recording in one call: ``exokit.filters.StreamFilter.replayable``)
    block_exact: ClassVar[bool] = True

    def __init__(
        self,
        fs: float,
        cutoff: float = 2.0,
        order: int = 2,
        init: Init = "zero",
        block: int | None = None,
    ) -> None:
        self.rectifier = Rectifier("full")
        self.lowpass = ButterLowpass(cutoff, fs, order, init, block)
        self.fs = self.lowpass.fs

    def reset(self) -> None:
        self.lowpass.reset()

    def process(self, block: np.ndarray) -> np.ndarray:
        return self.lowpass.process(np.abs(_as_block(block)))

    def group_delay(self, f: float = 0.0) -> float:
        return self.lowpass.group_delay(f)


class MovingRms(_ShapeGuard):
    """RMS over the last ``window`` s (N = round(window fs) >= 1 samples), per channel.

    Each output is sqrt(mean of the squares of the last N samples, this one included).
    Before N samples have been seen the mean is over the samples seen so far (no zeros
    are invented). Each window is summed afresh (no running sum), so there is no drift.
    Delay: (N - 1) / (2 fs) s (the window's centre).
    """

    def __init__(self, window: float, fs: float) -> None:
        self.fs = _check_fs(fs)
        if not window > 0:
            raise ValueError(f"window must be > 0 s, found {window}")
        self.window = float(window)
        self.n = max(1, round(window * self.fs))
        self.reset()

    def reset(self) -> None:
        self._hist: np.ndarray | None = None
        self._seen = 0
        self._shape = None

    @property
    def delay(self) -> float:
        return (self.n - 1) / (2.0 * self.fs)

    def process(self, block: np.ndarray) -> np.ndarray:
        x = _as_block(block)
        k = x.shape[0]
        if k == 0:
            return x.copy()
        self._check_shape(x)
        m = x[0].size
        sq = np.square(x.reshape(k, m))
        if self._hist is None:
            self._hist = np.zeros((self.n - 1, m))
        ext = np.concatenate((self._hist, sq), axis=0)
        sums = sliding_window_view(ext, self.n, axis=0).sum(axis=-1)  # (k, m)
        counts = np.minimum(self._seen + np.arange(1, k + 1), self.n).astype(np.float64)
        self._seen = min(self._seen + k, self.n)
        self._hist = ext[ext.shape[0] - (self.n - 1) :].copy()
        return np.sqrt(sums / counts[:, None]).reshape(x.shape)


class Offset:
    """y = x - offset (a sensor zero: tare, encoder zero); ``offset`` 0 until set."""

    def __init__(self) -> None:
        self.offset: float | np.ndarray = 0.0

    def reset(self) -> None:
        """Keeps the offset (a calibration survives a restart of the stream)."""

    def process(self, block: np.ndarray) -> np.ndarray:
        return _as_block(block) - self.offset


class MvcNormalize(_ShapeGuard):
    """Divide by a maximum voluntary contraction value: y = scale * x / MVC.

    ``mvc`` fixed (scalar or one per channel), or set by ``calibrate(block)`` (the block's
    maximum per channel, as seed 000's E_max = max of the rectified, low-passed EMG).
    With ``mvc=None`` and no calibration, MVC is the running maximum of the input so far
    (this sample included), floored at ``floor``: an online stand-in for a post-hoc E_max.
    ``scale`` 1 gives a fraction (unit "1"), 100 gives %MVC. ``reset()`` restarts the
    running maximum but keeps a fixed or calibrated MVC.
    """

    #: same output to the last bit however the input is cut into blocks (a replay
    #: may filter a whole recording in one call: ``exokit.filters.StreamFilter.replayable``)
    block_exact: ClassVar[bool] = True

    def __init__(
        self,
        mvc: float | Sequence[float] | np.ndarray | None = None,
        scale: float = 1.0,
        floor: float = 1e-12,
    ) -> None:
        self.scale = float(scale)
        self.floor = float(floor)
        self.mvc: np.ndarray | None = None
        if mvc is not None:
            self.mvc = self._checked(np.asarray(mvc, dtype=np.float64), "mvc")
        self.reset()

    @staticmethod
    def _checked(mvc: np.ndarray, what: str) -> np.ndarray:
        if not np.all(np.isfinite(mvc)) or np.any(mvc <= 0):
            raise ValueError(f"{what} must be finite and > 0, found {mvc.tolist()}")
        return mvc

    def reset(self) -> None:
        self._runmax: np.ndarray | None = None
        self._shape = None

    def calibrate(self, block: np.ndarray) -> np.ndarray:
        """Fix MVC to the maximum of ``block`` per channel (NaNs ignored) and return it."""
        x = _as_block(block)
        if x.shape[0] == 0:
            raise ValueError("cannot calibrate MVC from an empty block")
        with np.errstate(all="ignore"):
            mvc = np.nanmax(x, axis=0)
        self.mvc = self._checked(np.asarray(mvc, dtype=np.float64), "calibrated MVC")
        return self.mvc

    def process(self, block: np.ndarray) -> np.ndarray:
        x = _as_block(block)
        if x.shape[0] == 0:
            return x.copy()
        if self.mvc is not None:
            return x * (self.scale / self.mvc)
        self._check_shape(x)
        if self._runmax is None:
            self._runmax = np.full(x.shape[1:], -np.inf)
        runmax = np.fmax.accumulate(np.concatenate((self._runmax[None], x), axis=0), axis=0)[1:]
        self._runmax = runmax[-1].copy()
        return x * self.scale / np.maximum(runmax, self.floor)


class ZeroOrderHold(_ShapeGuard):
    """Hold the last finite sample: over NaN/inf gaps, and across a change of rate.

    ``process(block)`` keeps the rate: each non-finite sample is replaced, per channel, by
    the last finite one before it (NaN until the first finite sample). ``decimate(block)``
    returns one sample per call: the block's last finite sample (``mode="last"``) or the
    mean of its finite samples (``mode="mean"``, a boxcar average); with nothing finite
    in the block (or an empty block) it repeats the previous output.
    """

    def __init__(self, mode: Literal["last", "mean"] = "last") -> None:
        if mode not in ("last", "mean"):
            raise ValueError(f"mode must be 'last' or 'mean', found {mode!r}")
        self.mode = mode
        self.reset()

    def reset(self) -> None:
        self._held: np.ndarray | None = None
        self._shape = None

    def _start(self, x: np.ndarray) -> np.ndarray:
        self._check_shape(x)
        if self._held is None:
            self._held = np.full(x.shape[1:], np.nan)
        return self._held

    def process(self, block: np.ndarray) -> np.ndarray:
        x = _as_block(block)
        if x.shape[0] == 0:
            return x.copy()
        held = self._start(x)
        ext = np.concatenate((held[None], x), axis=0)
        ok = np.isfinite(ext)
        ok[0] = True
        idx = np.where(ok, np.arange(ext.shape[0]).reshape((-1,) + (1,) * (x.ndim - 1)), 0)
        idx = np.maximum.accumulate(idx, axis=0)
        y = np.take_along_axis(ext, idx, axis=0)[1:]
        self._held = y[-1].copy()
        return y

    def decimate(self, block: np.ndarray) -> float | np.ndarray:
        """One sample summarising ``block`` (scalar for scalar signals)."""
        x = _as_block(block)
        if x.shape[0] == 0:
            if self._held is None:
                return float("nan")
            return float(self._held) if self._held.ndim == 0 else self._held.copy()
        held = self._start(x)
        ok = np.isfinite(x)
        if self.mode == "last":
            y = self.process(x)[-1]
        else:
            cnt = ok.sum(axis=0)
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = np.where(ok, x, 0.0).sum(axis=0) / cnt
            y = np.where(cnt > 0, mean, held)
            self._held = np.array(y, dtype=np.float64)
        return float(y) if np.ndim(y) == 0 else np.array(y)


class Differentiator(_ShapeGuard):
    """Time derivative (unit/s) of a sampled signal, smoothed, with a known delay.

    ``method="backward"``: backward difference fs (x[k] - x[k-1]) then a Butterworth
    low-pass (``cutoff``, ``order``). Exact for a ramp (after the low-pass settles); for
    slow signals it equals x'(t - delay), delay = 1/(2 fs) + the low-pass's DC group delay.

    ``method="savgol"``: Savitzky-Golay derivative over the last W = ``window`` samples (odd),
    polynomial order ``polyorder``, evaluated at the window's centre: exact for polynomials
    up to ``polyorder`` with delay (W - 1) / (2 fs), linear phase (no low-pass lag beyond).

    Start: as if the signal had been constant at its first sample (derivative 0).
    ``block``: samples per step, as for ``SosFilter`` (picks the low-pass's kernel).
    """

    def __init__(
        self,
        fs: float,
        method: Literal["backward", "savgol"] = "backward",
        cutoff: float = 20.0,
        order: int = 2,
        window: int = 11,
        polyorder: int = 2,
        block: int | None = None,
    ) -> None:
        self.fs = _check_fs(fs)
        self.method = method
        if method == "backward":
            self.lowpass: ButterLowpass | None = ButterLowpass(
                cutoff, self.fs, order, "zero", block
            )
            self.coeffs = np.array([-1.0, 1.0]) * self.fs  # applied to (x[k-1], x[k])
        elif method == "savgol":
            window = int(window)
            if window < 3 or window % 2 == 0:
                raise ValueError(f"savgol window must be an odd number >= 3, found {window}")
            if not 1 <= polyorder < window:
                raise ValueError(f"savgol polyorder must be in 1..{window - 1}, found {polyorder}")
            self.lowpass = None
            # "dot" coefficients apply to the window x[k-W+1..k] in time order.
            self.coeffs = design(
                "savgol_coeffs", window, polyorder, deriv=1, delta=1.0 / self.fs, use="dot"
            )
        else:
            raise ValueError(f"method must be 'backward' or 'savgol', found {method!r}")
        self.window = self.coeffs.size
        self.reset()

    def reset(self) -> None:
        self._hist: np.ndarray | None = None  # last W-1 samples, oldest first
        self._shape = None
        if self.lowpass is not None:
            self.lowpass.reset()

    @property
    def delay(self) -> float:
        """Delay (s) of the derivative estimate for slowly varying signals."""
        if self.lowpass is not None:
            return 0.5 / self.fs + self.lowpass.group_delay(0.0)
        return (self.window - 1) / (2.0 * self.fs)

    def process(self, block: np.ndarray) -> np.ndarray:
        x = _as_block(block)
        k = x.shape[0]
        if k == 0:
            return x.copy()
        self._check_shape(x)
        m = x[0].size
        x2 = x.reshape(k, m)
        if self._hist is None:
            self._hist = np.repeat(x2[:1], self.window - 1, axis=0)
        ext = np.concatenate((self._hist, x2), axis=0)
        self._hist = ext[ext.shape[0] - (self.window - 1) :].copy()
        if self.window == 2:
            d = (ext[1:] - ext[:-1]) * self.fs
        else:
            # windows[j] holds ext[j..j+W-1], oldest first, as the coefficients expect.
            d = sliding_window_view(ext, self.window, axis=0) @ self.coeffs
        y = d.reshape(x.shape)
        return self.lowpass.process(y) if self.lowpass is not None else y


class Cascade:
    """Filters applied in order (each one's output feeds the next)."""

    def __init__(self, *stages: object) -> None:
        self.stages = stages

    def reset(self) -> None:
        for s in self.stages:
            s.reset()  # type: ignore[attr-defined]

    def process(self, block: np.ndarray) -> np.ndarray:
        y = _as_block(block)
        for s in self.stages:
            y = s.process(y)  # type: ignore[attr-defined]
        return y
