"""What stands in for a replayed session's devices: recorded samples fed tick by tick.

A :class:`Feed` hands out one signal's recorded samples at the ticks they arrived; a
:class:`ReplayDevice` writes a device's recorded outputs through feeds; a
:class:`FramePlayer` (``--frames``) sends recorded CAN frames to the real drivers on
in-process buses. See ``exokit.recording.replay``.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from exokit.component import ComponentContext
from exokit.device import Device
from exokit.errors import SessionFault
from exokit.recording import format as fmt
from exokit.signals import Signal
from exokit.transport import Transports
from exokit.world import World, WorldConfig

EPS = 1e-9


class Feed:
    """Recorded samples of one signal, handed out tick by tick (see the module docstring)."""

    __slots__ = ("_ei", "_exc", "_sorted", "end", "n", "pos", "t", "tl", "v", "vl")

    def __init__(
        self,
        t: np.ndarray,
        v: np.ndarray,
        exceptions: list[tuple[float, float, np.ndarray]] | None = None,
    ) -> None:
        self.t = np.ascontiguousarray(t, dtype=np.float64)
        self.v = np.ascontiguousarray(v, dtype=np.float64)
        self.tl = self.t.tolist()
        self.vl = self.v.tolist() if self.v.ndim == 1 else None
        self.n = len(self.tl)
        self.pos = 0
        self.end = self.tl[-1] if self.n else -math.inf
        self._exc = exceptions or []
        self._ei = 0
        # timestamps in order (as recorded): the arrival count is one bisection
        self._sorted = bool(np.all(self.t[1:] >= self.t[:-1]))

    def upto(self, now: float) -> int:
        """How many samples have arrived by tick ``now``."""
        exc = self._exc
        while self._ei < len(exc) and exc[self._ei][1] < now - EPS:
            self._ei += 1
        if self._ei < len(exc) and exc[self._ei][0] < now - EPS:
            pairs = exc[self._ei][2]
            k = int(np.searchsorted(pairs[:, 0], now + EPS, side="right")) - 1
            return max(self.pos, int(pairs[k, 1]) if k >= 0 else self.pos)
        tl, b, lim = self.tl, self.pos, now + EPS
        if self._sorted:  # the first sample after ``lim`` (the loop below, in C)
            return bisect_right(tl, lim, b)
        n = self.n
        while b < n and tl[b] <= lim:
            b += 1
        return b

    def deliver(self, now: float, sig: Signal) -> None:
        """Write the samples that arrive at tick ``now`` into ``sig`` with their timestamps."""
        a = self.pos
        if self._sorted and not self._exc:  # ``upto``'s common case, without the call
            b = bisect_right(self.tl, now + EPS, a)
        else:
            b = self.upto(now)
        if b <= a:
            return
        if b > self.n:
            b = self.n
        if b == a + 1 and self.tl[a] == now:
            sig.write(self.vl[a] if self.vl is not None else self.v[a])  # same stamp: now
        else:
            sig.write_block(self.v[a:b], self.t[a:b])
        self.pos = b


class ReplayDevice(Device):
    """Stands in for a manifest's device: writes its recorded outputs, sends nothing."""

    plugin_name: ClassVar[str] = "replay"

    def __init__(
        self,
        name: str,
        params: BaseModel,
        ctx: ComponentContext,
        *,
        driver: type[Device[Any]],
        feeds: dict[str, Feed],
        data_end: float | None = None,
    ) -> None:
        super().__init__(name, params, ctx)
        self.driver = driver
        self.feeds = feeds
        self.data_end = math.inf if data_end is None else data_end
        self.plugin_name = f"replay:{driver.plugin_name}"  # type: ignore[misc]

    def configure(self) -> None:
        self._pairs = [
            (f, self.outputs[p].signal) for p, f in self.feeds.items() if p in self.outputs
        ]

    def read(self) -> None:
        now = self.now
        if now > self.data_end + EPS:
            raise SessionFault(self.name, f"the recording ends at t = {self.data_end:.4f} s")
        for feed, sig in self._pairs:
            feed.deliver(now, sig)

    def write(self) -> None:
        """Commands passed the safety stage; in an open-loop replay they go nowhere."""

    def summary(self) -> dict[str, Any]:
        return {
            "replayed_samples": sum(f.pos for f in self.feeds.values()),
            "driver": self.driver.plugin_name,
        }


def frame_interface() -> str:
    """The python-can interface a frame replay runs its drivers on: ``exosim`` (the
    in-process, lock-free, never-blocking bus of the simulated rigs, registered as a
    ``can.interface`` entry point) where it is installed, else python-can's ``virtual``."""
    from can.interfaces import VALID_INTERFACES

    return "exosim" if "exosim" in VALID_INTERFACES else "virtual"


class FramePlayer(World):
    """Sends recorded received frames to real drivers on in-process buses, tick by tick.

    Each device's frames go out on a bus of its own (``interface``: ``exosim`` or
    ``virtual``); a frame recorded at time t is sent at the first tick at or after t, in
    recorded order. Where the bus is an exosim channel its clock is set to the frame's
    recorded time, so the driver sees the recorded receive timestamp (``virtual`` stamps
    wall time). What the drivers send is collected in ``tx``.
    """

    plugin_name: ClassVar[str] = "_exokit_frame_player"

    def __init__(
        self,
        config: WorldConfig,
        frames: dict[str, tuple[str, np.ndarray]],
        interface: str = "virtual",
        transports: Transports | None = None,
    ) -> None:
        super().__init__(config)
        self.transports = transports or Transports()  # the session's: its buses' scope
        self.frames = frames  # device -> (channel, recorded FRAME_DTYPE array)
        self.interface = interface
        self.sent: dict[str, int] = {d: 0 for d in frames}
        self.tx: dict[str, list[tuple[int, bytes]]] = {d: [] for d in frames}
        self._buses: dict[str, Any] = {}
        # per device: [name, bus, times, ids, data, extended, exosim channel or None, msg]
        self._rx: list[list[Any]] = []

    def start(self) -> None:
        import can

        for dev, (channel, f) in self.frames.items():
            bus = can.Bus(**self.transports.bus_args(self.interface, channel))
            self._buses[dev] = bus
            rx = f[(f["flags"] & fmt.FLAG_TX) == 0]
            width = rx.dtype["data"].shape[0]
            flat = np.ascontiguousarray(rx["data"]).tobytes()
            data = [flat[i * width : i * width + n] for i, n in enumerate(rx["length"].tolist())]
            ext = ((rx["flags"] & fmt.FLAG_EXTENDED) != 0).tolist()
            self._rx.append(
                [
                    dev,
                    bus,
                    rx["time"].tolist(),
                    rx["arbitration_id"].tolist(),
                    data,
                    ext,
                    getattr(bus, "sim_channel", None),
                    can.Message(is_extended_id=False),
                ]
            )

    def step(self, dt: float, now: float) -> None:
        lim = now + EPS
        sent = self.sent
        for dev, bus, times, ids, data, ext, ch, msg in self._rx:
            tx = self.tx[dev]
            recv = bus.recv
            while (got := recv(0.0)) is not None:  # what the driver sent
                tx.append((got.arbitration_id, bytes(got.data)))
            i = sent[dev]
            n = len(times)
            if i < n and times[i] <= lim:
                send = bus.send
                while i < n and times[i] <= lim:
                    # one message object, refilled: both buses copy what they are sent
                    msg.arbitration_id = ids[i]
                    msg.is_extended_id = ext[i]
                    d = data[i]
                    msg.data = d
                    msg.dlc = len(d)
                    if ch is not None:
                        ch.now = times[i]
                    send(msg)
                    i += 1
                sent[dev] = i

    def close(self) -> None:
        for dev, bus in self._buses.items():
            while (msg := bus.recv(0.0)) is not None:
                self.tx[dev].append((msg.arbitration_id, bytes(msg.data)))
            bus.shutdown()
        self._buses.clear()
