"""The public base of a stream filter: one input ``in``, one output ``out``, state between steps.

A stream filter reads every sample written to ``in`` since its last step (a 1 kHz EMG read
by a 250 Hz component arrives as 4 samples), filters them sample by sample with state
carried between steps, and writes them to ``out`` with the input's own timestamps: the
output has the input's rate and shape and, unless the subclass's output port says
otherwise, its unit. Every built-in filter (``lowpass``, ``envelope``, ``moving_rms``, ...)
is one; so is the tutorial's example (``docs/tutorials/filter.md``).

A subclass implements

* ``plugin_name`` (the name manifests use) and a pydantic ``Params`` model (base it on
  ``exokit.component.PluginParams``: unknown keys refused, floats finite);
* ``build(fs) -> BlockFilter``: check the parameters against the input signal's sample rate
  ``fs`` (Hz) (``below_nyquist`` for a frequency) and return the filter, an object with
  ``process(block) -> block`` and ``reset()`` (``BlockFilter``). A block is an array of shape
  ``(n, *sample_shape)``, ``n >= 0``; ``process`` returns ``n`` filtered samples and keeps
  what it needs of the past, so a signal fed in blocks of any sizes filters as if whole.
  A ``ValueError`` raised by ``build`` becomes a manifest error naming the component.

and may override ``input_ports`` / ``output_ports`` (e.g. ``PortSpec(like="in", unit="1")``
for an output in another unit). The base does the rest: ``check()`` (run when the session
is built, so ``exokit validate`` reports a bad parameter) calls ``build``; ``configure``
builds it again and binds the ports; ``activate()`` calls ``reset()``, so a session that
re-activates after a fault starts its filters afresh; ``step`` moves the new samples
through ``process``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Protocol

import numpy as np

from exokit.component import Component, P
from exokit.errors import ManifestError, SessionFault
from exokit.signals import PortSpec

__all__ = ["BlockFilter", "StreamFilter"]


class BlockFilter(Protocol):
    """What ``StreamFilter.build`` returns: a filter fed block by block."""

    def process(self, block: np.ndarray) -> np.ndarray:
        """Filter ``block`` (``(n, *shape)``, n >= 0) and return the ``n`` output samples."""
        ...

    def reset(self) -> None:
        """Forget the past: the next ``process`` starts from the filter's initial state."""
        ...


class StreamFilter(Component[P]):
    """Base of block-in, block-out filters (kind ``filter``): a subclass implements ``build``.

    ``build(fs)`` checks the parameters against the input's sample rate ``fs`` (Hz) and
    returns a ``BlockFilter``; ``self.filter`` holds it once the session is built.
    """

    kind: ClassVar[str] = "filter"
    input_ports: ClassVar[dict[str, PortSpec]] = {
        "in": PortSpec(description="signal to filter, any rate, shape and unit")
    }
    output_ports: ClassVar[dict[str, PortSpec]] = {
        "out": PortSpec(like="in", description="filtered signal: same rate, shape and unit")
    }

    filter: Any

    # -- for subclasses ------------------------------------------------------------------
    @property
    def sample_rate(self) -> float:
        """Sample rate (Hz) of the input signal: the rate the filter is designed for."""
        return float(self.inputs["in"].spec.sample_rate)

    @property
    def samples_per_step(self) -> int:
        """How many input samples a step usually brings: ceil(input rate / component rate).
        A hint for filters whose cost is per call (``dsp.SosFilter`` picks its kernel by it)."""
        return max(1, math.ceil(self.sample_rate / self.ctx.rate - 1e-9))

    def param_path(self, key: str) -> str:
        """Manifest path of parameter ``key`` (``components.<name>.params.<key>``)."""
        return f"components.{self.name}.params.{key}"

    def below_nyquist(self, key: str, value: float) -> None:
        """Raise a ManifestError naming ``key`` unless ``value`` (Hz) is below the input
        signal's Nyquist frequency."""
        fs = self.sample_rate
        nyq = fs / 2.0
        if not value < nyq:
            raise ManifestError(
                f"{self.plugin_name} {self.name!r}: {key} {value:g} Hz is not below the Nyquist "
                f"frequency {nyq:g} Hz of input signal {self.inputs['in'].spec.name!r} "
                f"({fs:g} Hz)",
                path=self.param_path(key),
                expected=f"a frequency below {nyq:g} Hz",
                found=f"{value:g}",
            )

    # the names the built-in filters use
    _key = param_path
    _below_nyquist = below_nyquist

    def build(self, fs: float) -> BlockFilter:
        """Return the filter for input sample rate ``fs`` (Hz), parameters checked first."""
        raise NotImplementedError(f"{type(self).__name__} must implement build(fs)")

    # -- lifecycle ------------------------------------------------------------------------
    def check(self) -> None:
        """Every parameter check against the input signal (Nyquist, channel counts), run
        when the session is built so ``exokit validate`` reports it: builds the filter
        (which opens nothing); ``configure`` repeats it."""
        fs = self.sample_rate
        if not (math.isfinite(fs) and fs > 0):
            raise ManifestError(
                f"{self.plugin_name} {self.name!r}: input signal "
                f"{self.inputs['in'].spec.name!r} has no usable sample rate",
                path=f"components.{self.name}.inputs.in",
                expected="a signal with a positive sample rate",
                found=f"{fs}",
            )
        try:
            self.filter = self.build(fs)
        except ValueError as e:  # anything the explicit checks did not catch
            raise ManifestError(
                f"{self.plugin_name} {self.name!r}: {e}", path=f"components.{self.name}.params"
            ) from e

    # -- open-loop replay -----------------------------------------------------------------
    #: this filter's whole output, computed ahead by a replay (``replay_output``), or None
    _replayed: np.ndarray | None = None

    def replayable(self) -> bool:
        """True when ``out`` is a fixed function of the sequence of samples on ``in``, so
        a replay may compute it for the whole recorded input in one call: the filter
        declares ``block_exact`` (its output does not depend, to the last bit, on how the
        input is cut into blocks), no event changes it (``on_event`` not overridden) and
        its step is this base's (which a replayed filter feeds only timestamps)."""
        return (
            bool(getattr(self.filter, "block_exact", False))
            and type(self).on_event is Component.on_event
            and type(self).step is StreamFilter.step
        )

    def replay_output(self, out: np.ndarray) -> None:
        """Open-loop replay: ``out`` is this filter's output for the whole recorded input
        (a :meth:`replayable` filter's, computed by a fresh ``build`` of it). Each step then
        writes the next as many samples as it read, with the input's timestamps, instead of
        filtering them: the same samples, one slice instead of a filter call. After a
        re-activation (``reset()``) it filters live again."""
        self._replayed = out

    # -- lifecycle ------------------------------------------------------------------------
    def configure(self) -> None:
        self.check()
        self._read = self.inputs["in"].block_with_times
        self._write = self.outputs["out"].write_block
        self._process = self.filter.process
        self._activations = 0
        if self._replayed is not None:
            self._process = _ReplayedOutput(self._replayed, self.name)
            self._read = self._read_times

    def activate(self) -> None:
        self.filter.reset()
        self._activations = getattr(self, "_activations", 0) + 1
        if self._activations > 1:  # started afresh after a fault: the filter runs live
            self._process = self.filter.process
            self._read = self.inputs["in"].block_with_times

    def _read_times(self) -> tuple[np.ndarray, np.ndarray]:
        """A replayed filter's read: its output is known, so only how many samples came
        and their timestamps are needed; the times stand in for the values, which the
        replayed output (``_ReplayedOutput``) only counts."""
        t = self.inputs["in"].block_times()
        return t, t

    def step(self) -> None:
        t, x = self._read()
        if len(t):
            self._write(self._process(x), t)


class _ReplayedOutput:
    """Hands out a filter's precomputed output block by block (``replay_output``)."""

    __slots__ = ("name", "out", "pos")

    def __init__(self, out: np.ndarray, name: str) -> None:
        self.out = out
        self.name = name
        self.pos = 0

    def __call__(self, block: np.ndarray) -> np.ndarray:
        a = self.pos
        b = a + len(block)
        if b > len(self.out):
            raise SessionFault(
                self.name,
                f"read {b} input samples, but its replayed output has {len(self.out)}",
            )
        self.pos = b
        return self.out[a:b]
