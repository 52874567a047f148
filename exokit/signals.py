"""Signals: the data plane of a session.

A signal is a named channel (``elbow.angle``, ``biceps.emg``) with a unit, a per-sample
shape, a sample rate and exactly one writer. Samples are kept in a ring buffer so that a
reader running slower than the writer sees every sample written since it last looked
(a 1 kHz EMG signal arrives in a 250 Hz filter as a block of four samples).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exokit.errors import SessionFault


@dataclass(frozen=True)
class PortSpec:
    """What a component declares about one of its input or output ports.

    ``unit`` and ``shape`` describe one sample. ``like`` names an input whose unit, shape
    and sample rate an output copies (a filter passes its input's unit through).
    ``samples_per_step`` is how many samples an output writes each time its component
    steps (a 1 kHz EMG ADC stepped at 250 Hz writes 4); ``None`` means 1, except for a
    ``like`` port, which then keeps its input's sample rate (a filter writes a block as long
    as the one it read). An ``optional`` input may be left unbound.
    """

    unit: str | None = None
    shape: tuple[int, ...] = ()
    like: str | None = None
    samples_per_step: int | None = None
    optional: bool = False
    description: str = ""


@dataclass(frozen=True)
class SignalSpec:
    """A signal as the session knows it: name, unit, sample shape, rate, writer."""

    name: str
    unit: str
    shape: tuple[int, ...]
    sample_rate: float
    writer: str


class Timebase:
    """The executive's notion of "now" (s), shared by every signal and component.

    Components never read a clock; they read the tick time the executive sets here.
    """

    __slots__ = ("now",)

    def __init__(self) -> None:
        self.now = 0.0


class Signal:
    """One signal's ring buffer of samples and their timestamps (s)."""

    __slots__ = (
        "_ages",
        "_cap",
        "count",
        "latest",
        "latest_time",
        "spec",
        "tbuf",
        "timebase",
        "vbuf",
    )

    def __init__(self, spec: SignalSpec, timebase: Timebase, capacity: int = 256) -> None:
        self.spec = spec
        self.timebase = timebase
        self._cap = int(capacity)
        self.vbuf = np.zeros((self._cap, *spec.shape), dtype=np.float64)
        self.tbuf = np.full(self._cap, np.nan)
        self.count = 0
        self.latest: float | np.ndarray = (
            float("nan") if not spec.shape else np.full(spec.shape, np.nan)
        )
        self.latest_time = float("-inf")
        self._ages: dict[int, np.ndarray] = {}  # n -> ages (s) of a block's samples

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def capacity(self) -> int:
        return self._cap

    def write(self, value: float | np.ndarray) -> None:
        """Append one sample stamped with the current tick time."""
        i = self.count % self._cap
        self.vbuf[i] = value
        t = self.timebase.now
        self.tbuf[i] = t
        self.count += 1
        self.latest = value if not self.spec.shape else self.vbuf[i].copy()
        self.latest_time = t

    def write_block(self, values: np.ndarray, times: np.ndarray | None = None) -> None:
        """Append a block of samples; the last one is stamped now unless ``times`` is given."""
        n = len(values)
        if n == 0:
            return
        if n > self._cap:
            raise SessionFault(
                self.spec.writer,
                f"block of {n} samples exceeds the "
                f"{self._cap}-sample buffer of signal {self.spec.name!r}",
            )
        if times is None:
            ages = self._ages.get(n)
            if ages is None:
                ages = self._ages[n] = np.arange(n - 1, -1, -1) / self.spec.sample_rate
            times = self.timebase.now - ages
        start = self.count % self._cap
        end = start + n
        if end <= self._cap:
            self.vbuf[start:end] = values
            self.tbuf[start:end] = times
        else:
            k = self._cap - start
            self.vbuf[start:] = values[:k]
            self.vbuf[: n - k] = values[k:]
            self.tbuf[start:] = times[:k]
            self.tbuf[: n - k] = times[k:]
        self.count += n
        last = values[-1]
        self.latest = float(last) if not self.spec.shape else np.array(last, dtype=np.float64)
        self.latest_time = float(times[-1])

    def _behind(self, n: int) -> SessionFault:
        return SessionFault(
            self.spec.name, f"a reader fell {n} samples behind a {self._cap}-sample buffer"
        )

    def since(self, cursor: int) -> tuple[np.ndarray, np.ndarray, int]:
        """Samples written after ``cursor`` (a count), as copies: (times, values, new cursor)."""
        n = self.count - cursor
        if n <= 0:
            return _EMPTY_T, np.zeros((0, *self.spec.shape)), self.count
        if n > self._cap:
            raise self._behind(n)
        start = cursor % self._cap
        end = start + n
        if end <= self._cap:
            return self.tbuf[start:end].copy(), self.vbuf[start:end].copy(), self.count
        idx = np.arange(start, end) % self._cap
        return self.tbuf[idx], self.vbuf[idx], self.count

    def values_since(self, cursor: int) -> tuple[np.ndarray, int]:
        """Like :meth:`since` without the timestamps (one copy less): (values, new cursor)."""
        n = self.count - cursor
        if n <= 0:
            return np.zeros((0, *self.spec.shape)), self.count
        if n > self._cap:
            raise self._behind(n)
        start = cursor % self._cap
        end = start + n
        if end <= self._cap:
            return self.vbuf[start:end].copy(), self.count
        return self.vbuf[np.arange(start, end) % self._cap], self.count

    def times_since(self, cursor: int) -> tuple[np.ndarray, int]:
        """Like :meth:`since` without the values (one copy less): (times, new cursor)."""
        n = self.count - cursor
        if n <= 0:
            return _EMPTY_T, self.count
        if n > self._cap:
            raise self._behind(n)
        start = cursor % self._cap
        end = start + n
        if end <= self._cap:
            return self.tbuf[start:end].copy(), self.count
        return self.tbuf[np.arange(start, end) % self._cap], self.count


_EMPTY_T = np.zeros(0)


class Input:
    """A component's read end of a signal.

    ``value`` is the latest sample (NaN before the first write); ``block()`` returns every
    sample written since the previous ``block()`` call, so slow readers lose nothing.
    A ``delay`` of k ticks (declared in the manifest to break a dataflow loop) is honoured
    by the executive's ordering: the reader runs before the writer within a tick.
    """

    __slots__ = ("_cursor", "signal")

    def __init__(self, signal: Signal) -> None:
        self.signal = signal
        self._cursor = 0

    @property
    def value(self) -> float | np.ndarray:
        return self.signal.latest

    @property
    def ready(self) -> bool:
        """True once the signal has been written at least once (a sensor was heard)."""
        return self.signal.count > 0

    @property
    def time(self) -> float:
        """Timestamp (s) of the latest sample; -inf before the first write."""
        return self.signal.latest_time

    @property
    def spec(self) -> SignalSpec:
        return self.signal.spec

    def block(self) -> np.ndarray:
        """Values written since the last call (shape ``(n, *shape)``)."""
        values, self._cursor = self.signal.values_since(self._cursor)
        return values

    def block_with_times(self) -> tuple[np.ndarray, np.ndarray]:
        """Like ``block()`` but also returns the timestamps: (times, values)."""
        times, values, self._cursor = self.signal.since(self._cursor)
        return times, values

    def block_times(self) -> np.ndarray:
        """Like ``block_with_times()`` but only the timestamps (for a reader that knows the
        values already: a replay's precomputed filter)."""
        times, self._cursor = self.signal.times_since(self._cursor)
        return times


class Output:
    """A component's write end of a signal; the component is the signal's only writer."""

    __slots__ = ("signal", "write", "write_block")

    def __init__(self, signal: Signal) -> None:
        self.signal = signal
        # Bound once so that a component's per-tick write is a single call.
        self.write = signal.write
        self.write_block = signal.write_block

    @property
    def spec(self) -> SignalSpec:
        return self.signal.spec
