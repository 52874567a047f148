"""Streaming filters as exokit components (kind "filter"), wrapping ``exokit_plugins.dsp``.

Every filter has one input ``in`` and one output ``out``. Each step it reads every sample
written to ``in`` since its last step (a 1 kHz EMG read by a 250 Hz filter arrives as 4
samples), filters them sample by sample with state carried between steps, and writes
them to ``out`` with the input's own timestamps: the output has the input's rate, shape
and (unless said otherwise) unit. The filter is designed for the *input signal's* sample
rate, known once ports are bound: ``check()`` (run at build, so ``exokit validate`` sees it)
builds the filter, and a frequency at or above that signal's Nyquist frequency is a
manifest error naming the key. ``activate()`` resets the filter state, so a session that
re-activates after a fault starts its filters afresh.

Exceptions to "same signal out": ``differentiate`` (unit "<in>/s"), ``mvc_normalize``
(unit "1" or "%MVC"), ``zero_order_hold`` (one sample per step at the component's rate).
An output ``PortSpec(like="in", unit=...)`` with an explicit unit keeps the input's shape
and rate but not its unit; the unit ``"{in}/s"`` means "the unit of input ``in``, per
second" (the core substitutes ``{in}``), so rad becomes rad/s.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, model_validator

from exokit.component import Component
from exokit.errors import ManifestError
from exokit.events import CALIBRATION_END, CALIBRATION_START, Event
from exokit.filters import StreamFilter
from exokit.signals import PortSpec
from exokit_plugins import dsp

_INIT_DOC = "initial state: 'first' = steady state on the first sample, 'zero' = at rest"


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid", defer_build=True)


# The base is public in the core (exokit.filters.StreamFilter); the built-ins keep its old name.
_StreamFilter = StreamFilter


# ------------------------------------------------------------------------------------------


class LowpassParams(_Params):
    cutoff: PositiveFloat = Field(10.0, description="-3 dB frequency (Hz)")
    order: int = Field(2, ge=1, le=12)
    init: Literal["first", "zero"] = Field("first", description=_INIT_DOC)


class Lowpass(_StreamFilter):
    """Butterworth low-pass (sosfilt with carried state); -3 dB at ``cutoff``."""

    plugin_name: ClassVar[str] = "lowpass"
    Params: ClassVar[type[BaseModel]] = LowpassParams

    def build(self, fs: float) -> dsp.ButterLowpass:
        p = self.params
        self._below_nyquist("cutoff", p.cutoff)
        return dsp.ButterLowpass(p.cutoff, fs, p.order, p.init, self.samples_per_step)


class HighpassParams(_Params):
    cutoff: PositiveFloat = Field(20.0, description="-3 dB frequency (Hz)")
    order: int = Field(2, ge=1, le=12)
    init: Literal["first", "zero"] = Field("first", description=_INIT_DOC)


class Highpass(_StreamFilter):
    """Butterworth high-pass; -3 dB at ``cutoff`` (20 Hz removes EMG motion artefact)."""

    plugin_name: ClassVar[str] = "highpass"
    Params: ClassVar[type[BaseModel]] = HighpassParams

    def build(self, fs: float) -> dsp.ButterHighpass:
        p = self.params
        self._below_nyquist("cutoff", p.cutoff)
        return dsp.ButterHighpass(p.cutoff, fs, p.order, p.init, self.samples_per_step)


class BandpassParams(_Params):
    low: PositiveFloat = Field(20.0, description="lower -3 dB edge (Hz)")
    high: PositiveFloat = Field(450.0, description="upper -3 dB edge (Hz)")
    order: int = Field(4, ge=1, le=12, description="per edge (filter order is 2*order)")
    init: Literal["first", "zero"] = Field("first", description=_INIT_DOC)

    @model_validator(mode="after")
    def _ordered(self) -> BandpassParams:
        if not self.low < self.high:
            raise ValueError(f"low ({self.low} Hz) must be below high ({self.high} Hz)")
        return self


class Bandpass(_StreamFilter):
    """Butterworth band-pass (default 20-450 Hz, the sEMG band); -3 dB at both edges."""

    plugin_name: ClassVar[str] = "bandpass"
    Params: ClassVar[type[BaseModel]] = BandpassParams

    def build(self, fs: float) -> dsp.ButterBandpass:
        p = self.params
        self._below_nyquist("high", p.high)
        return dsp.ButterBandpass(p.low, p.high, fs, p.order, p.init, self.samples_per_step)


class NotchParams(_Params):
    freq: PositiveFloat = Field(50.0, description="mains frequency (Hz): 50 or 60")
    quality: PositiveFloat = Field(30.0, description="Q = freq / -3 dB bandwidth")
    harmonics: int = Field(1, ge=1, le=20, description="notch freq, 2 freq, ... (this many)")
    init: Literal["first", "zero"] = Field("first", description=_INIT_DOC)


class NotchFilter(_StreamFilter):
    """IIR notch at the mains frequency (and optionally its harmonics)."""

    plugin_name: ClassVar[str] = "notch"
    Params: ClassVar[type[BaseModel]] = NotchParams

    def build(self, fs: float) -> dsp.Notch:
        p = self.params
        self._below_nyquist("freq", p.freq)
        top = p.freq * p.harmonics
        if not top < fs / 2.0:
            raise ManifestError(
                f"notch {self.name!r}: harmonic {p.harmonics} of {p.freq:g} Hz ({top:g} Hz) is "
                f"not below the Nyquist frequency {fs / 2:g} Hz of input signal "
                f"{self.inputs['in'].spec.name!r} ({fs:g} Hz)",
                path=self._key("harmonics"),
                expected=f"at most {math.ceil(fs / 2 / p.freq) - 1} harmonics",
                found=str(p.harmonics),
            )
        return dsp.Notch(fs, p.freq, p.quality, p.harmonics, p.init, self.samples_per_step)


class RectifierParams(_Params):
    mode: Literal["full", "half"] = "full"


class RectifierFilter(_StreamFilter):
    """Full-wave (|x|) or half-wave rectifier."""

    plugin_name: ClassVar[str] = "rectifier"
    Params: ClassVar[type[BaseModel]] = RectifierParams

    def build(self, fs: float) -> dsp.Rectifier:
        return dsp.Rectifier(self.params.mode)


class EnvelopeParams(_Params):
    cutoff: PositiveFloat = Field(
        2.0, description="low-pass -3 dB frequency (Hz): 2 Hz seed 000, 8 Hz seed 001"
    )
    order: int = Field(2, ge=1, le=12)
    init: Literal["first", "zero"] = Field("zero", description=_INIT_DOC)


class EnvelopeFilter(_StreamFilter):
    """Linear envelope: full-wave rectification then a Butterworth low-pass."""

    plugin_name: ClassVar[str] = "envelope"
    Params: ClassVar[type[BaseModel]] = EnvelopeParams

    def build(self, fs: float) -> dsp.Envelope:
        p = self.params
        self._below_nyquist("cutoff", p.cutoff)
        return dsp.Envelope(fs, p.cutoff, p.order, p.init, self.samples_per_step)


class MovingRmsParams(_Params):
    window: PositiveFloat = Field(0.1, description="window length (s)")


class MovingRmsFilter(_StreamFilter):
    """RMS over a sliding window of ``window`` s of the input signal."""

    plugin_name: ClassVar[str] = "moving_rms"
    Params: ClassVar[type[BaseModel]] = MovingRmsParams

    def build(self, fs: float) -> dsp.MovingRms:
        return dsp.MovingRms(self.params.window, fs)


class MvcParams(_Params):
    mvc: PositiveFloat | list[PositiveFloat] | None = Field(
        None,
        description="MVC value(s) in the input's unit; omitted: running maximum of the input",
    )
    unit: Literal["1", "%MVC"] = Field("1", description="'1': fraction of MVC, '%MVC': percent")
    floor: PositiveFloat = Field(1e-9, description="smallest running-max MVC (avoids /0)")
    calibrate_on: str | None = Field(
        None,
        description="muscle of the session's mvc calibration step (session.calibration) "
        "whose maximum input sets MVC; until then the running maximum (or ``mvc``) applies",
    )


class _StepCalibrated(_StreamFilter):
    """A filter that sets itself from its input during one ``session.calibration`` step:
    ``_is_my_step(event)`` picks the step, ``_calibrate_from(x)`` gets every sample the
    filter read during it (rows), at the step's end; ``calibrated`` is then reported."""

    def _is_my_step(self, event: Event) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError

    def _calibrate_from(self, x: np.ndarray) -> list[float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def configure(self) -> None:
        super().configure()
        self._seen: list[np.ndarray] | None = None  # input read during the step
        self.calibrated: list[float] | None = None

    def step(self) -> None:
        t, x = self._read()
        if len(t):
            if self._seen is not None:
                self._seen.append(np.asarray(x, dtype=np.float64))
            self._write(self._process(x), t)

    def on_event(self, event: Event) -> None:
        if event.kind not in (CALIBRATION_START, CALIBRATION_END) or not self._is_my_step(event):
            return
        if event.kind == CALIBRATION_START:
            self._seen = []
        elif self._seen is not None:
            seen, self._seen = self._seen, None
            if not seen:
                raise ValueError(
                    f"{self.plugin_name} {self.name!r}: calibration step "
                    f"{event.data.get('step')} ({event.data.get('kind')}) gave no samples"
                )
            self.calibrated = self._calibrate_from(np.concatenate(seen))


class MvcNormalizeFilter(_StepCalibrated):
    """Normalise by maximum voluntary contraction (seed 000: %MVC = E / E_max).

    With ``mvc`` given it is fixed; without, MVC is the running maximum of the input so far
    (an online stand-in for seed 000's post-hoc E_max). ``calibrate(block)`` fixes it.
    """

    plugin_name: ClassVar[str] = "mvc_normalize"
    Params: ClassVar[type[BaseModel]] = MvcParams

    @classmethod
    def ports(cls, params: Any) -> tuple[dict[str, PortSpec], dict[str, PortSpec]]:
        out = PortSpec(unit=params.unit, like="in", description="EMG as a fraction/percent of MVC")
        return cls.input_ports, {"out": out}

    def build(self, fs: float) -> dsp.MvcNormalize:
        p = self.params
        mvc = p.mvc
        shape = self.inputs["in"].spec.shape
        if isinstance(mvc, list) and (len(shape) != 1 or shape[0] != len(mvc)):
            raise ManifestError(
                f"mvc_normalize {self.name!r}: one MVC per channel of input signal "
                f"{self.inputs['in'].spec.name!r}",
                path=self._key("mvc"),
                expected=f"a number or a list matching sample shape {shape}",
                found=f"a list of {len(mvc)}",
            )
        return dsp.MvcNormalize(mvc, 100.0 if p.unit == "%MVC" else 1.0, p.floor)

    def calibrate(self, block: np.ndarray) -> np.ndarray:
        """Fix MVC to the per-channel maximum of ``block`` (in the input's unit)."""
        return self.filter.calibrate(block)

    def replayable(self) -> bool:
        """Without ``calibrate_on`` no event changes the MVC and the step keeps no input
        (``_seen`` stays None): the output is a fixed function of the input sequence
        (``StreamFilter.replayable``)."""
        return self.params.calibrate_on is None and bool(getattr(self.filter, "block_exact", False))

    def _is_my_step(self, event: Event) -> bool:
        """The mvc step of ``calibrate_on``: the wearer contracts that muscle maximally, and
        MVC becomes the maximum input of the step (a rig does the same)."""
        muscle = self.params.calibrate_on
        return (
            muscle is not None
            and event.data.get("kind") == "mvc"
            and (event.data.get("muscle") == muscle)
        )

    def _calibrate_from(self, x: np.ndarray) -> list[float]:
        return np.atleast_1d(self.calibrate(x)).tolist()

    def summary(self) -> dict[str, Any]:
        return {} if self.calibrated is None else {"mvc": self.calibrated}


class CalibrationOffsetParams(_Params):
    step: Literal["tare", "encoder_zero"] = Field(
        description="the session.calibration step whose mean input sets the offset"
    )
    value: float | list[float] = Field(
        0.0,
        description="what the input should read during that step: 0 for a tare (N m), "
        "the known posture for an encoder zero (rad); one per channel or one for all",
    )


class CalibrationOffset(_StepCalibrated):
    """A sensor's zero from a calibration step: y = x - offset, offset = (mean of x during
    the session's ``step`` calibration step) - ``value``; 0 until that step has ended.
    A torque-sensor tare (``step: tare``, value 0) or an encoder zero at a known posture
    (``step: encoder_zero``, value = the posture), on a rig as in the sim."""

    plugin_name: ClassVar[str] = "calibration_offset"
    Params: ClassVar[type[BaseModel]] = CalibrationOffsetParams

    @classmethod
    def ports(cls, params: BaseModel) -> tuple[dict[str, PortSpec], dict[str, PortSpec]]:
        return cls.input_ports, {"out": PortSpec(like="in", description="input minus offset")}

    def build(self, fs: float) -> dsp.Offset:
        return dsp.Offset()

    def _is_my_step(self, event: Event) -> bool:
        return event.data.get("kind") == self.params.step

    def _calibrate_from(self, x: np.ndarray) -> list[float]:
        off = np.mean(x, axis=0) - np.asarray(self.params.value, dtype=np.float64)
        self.filter.offset = off
        return np.atleast_1d(off).tolist()

    def summary(self) -> dict[str, Any]:
        return {} if self.calibrated is None else {"offset": self.calibrated}


class ZohParams(_Params):
    mode: Literal["last", "mean"] = Field(
        "last", description="'last' finite sample of the step's block, or their 'mean'"
    )


class ZeroOrderHoldFilter(_StreamFilter):
    """Resample a (fast, block) signal to this component's rate: one sample per step.

    Each step writes the last finite sample that arrived since the previous step (or the
    mean of them, ``mode: mean``), and holds the previous output when nothing (finite)
    arrived: NaN gaps and missing frames are bridged. The output's unit and shape are the
    input's; its sample rate is the component's rate (the core must give the output
    signal rate = component rate x samples_per_step = component rate; checked here).
    """

    plugin_name: ClassVar[str] = "zero_order_hold"
    Params: ClassVar[type[BaseModel]] = ZohParams
    output_ports: ClassVar[dict[str, PortSpec]] = {
        "out": PortSpec(
            unit=None,
            like="in",
            samples_per_step=1,
            description="held signal: input's unit and shape, one sample per step",
        )
    }

    def build(self, fs: float) -> dsp.ZeroOrderHold:
        return dsp.ZeroOrderHold(self.params.mode)

    def check(self) -> None:
        """The output must run at the component's rate (see the class doc)."""
        super().check()
        out_fs = float(self.outputs["out"].spec.sample_rate)
        if not math.isclose(out_fs, float(self.ctx.rate), rel_tol=1e-9):
            raise ManifestError(
                f"zero_order_hold {self.name!r}: output signal "
                f"{self.outputs['out'].spec.name!r} must run at the component's rate",
                path=f"components.{self.name}.outputs.out",
                expected=f"{self.ctx.rate:g} Hz",
                found=f"{out_fs:g} Hz",
            )

    def configure(self) -> None:
        super().configure()
        self._decimate = self.filter.decimate
        self._write1 = self.outputs["out"].write
        self._read_block = self.inputs["in"].block

    def step(self) -> None:
        self._write1(self._decimate(self._read_block()))


class DifferentiateParams(_Params):
    method: Literal["backward", "savgol"] = Field(
        "backward", description="backward difference + low-pass, or Savitzky-Golay"
    )
    cutoff: PositiveFloat = Field(20.0, description="backward: low-pass -3 dB frequency (Hz)")
    order: int = Field(2, ge=1, le=12, description="backward: low-pass order")
    window: PositiveFloat = Field(
        0.011, description="savgol: window (s), rounded to an odd number of samples >= 3"
    )
    polyorder: int = Field(2, ge=1, le=6, description="savgol: polynomial order")
    unit: str | None = Field(None, description="output unit; default: input unit + '/s'")


class Differentiate(_StreamFilter):
    """Time derivative (input unit per second), smoothed; see ``dsp.Differentiator``.

    Delay (s) is ``self.filter.delay``: backward: 1/(2 fs) + the low-pass's DC group delay
    (11.7 ms for 20 Hz / 2nd order at 1 kHz); savgol: (W - 1) / (2 fs).
    """

    plugin_name: ClassVar[str] = "differentiate"
    Params: ClassVar[type[BaseModel]] = DifferentiateParams

    @classmethod
    def ports(cls, params: Any) -> tuple[dict[str, PortSpec], dict[str, PortSpec]]:
        unit = params.unit if params.unit is not None else "{in}/s"
        out = PortSpec(unit=unit, like="in", description="derivative: unit of 'in' per second")
        return cls.input_ports, {"out": out}

    def _window_samples(self, fs: float) -> int:
        """Odd number of samples nearest ``window * fs`` (ties up), more than ``polyorder``."""
        w = 2 * math.floor((self.params.window * fs - 1) / 2 + 0.5 + 1e-9) + 1
        least = max(3, self.params.polyorder + 1)
        least += 1 - least % 2
        return max(w, least)

    def build(self, fs: float) -> dsp.Differentiator:
        p = self.params
        if p.method == "backward":
            self._below_nyquist("cutoff", p.cutoff)
        return dsp.Differentiator(
            fs,
            p.method,
            p.cutoff,
            p.order,
            self._window_samples(fs),
            p.polyorder,
            self.samples_per_step,
        )


FILTERS: tuple[type[Component], ...] = (
    Lowpass,
    Highpass,
    Bandpass,
    NotchFilter,
    RectifierFilter,
    EnvelopeFilter,
    MovingRmsFilter,
    MvcNormalizeFilter,
    CalibrationOffset,
    ZeroOrderHoldFilter,
    Differentiate,
)
