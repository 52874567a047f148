"""CAN as a session transport: one python-can bus per wire, frames dispatched by id.

A session's :class:`exokit.transport.Transports` holds one :class:`CanTransport` per
``(side, interface, channel)``: ``side`` is ``"host"`` for the drivers (the control
computer's CAN controller) and ``"device"`` for the twins of a simulated world (the
devices' controllers on the far end of the wire). Every device gets a
:class:`CanEndpoint` on it: the ids it owns (:meth:`CanEndpoint.claim`), a receive queue,
``send``, the bus state. Why one bus per channel:

* PCAN and Kvaser allow one open per channel; arm3_hw.yaml has 11 devices on ``can0``.
* Draining is complete whatever the interface filters. python-can's ``BusABC.recv(0)``
  returns ``None`` when the frame at the head of its queue fails a software filter even
  though a matching one waits behind it (``virtual``, and every interface that filters in
  software), so a driver looping "until ``recv`` returns ``None``" went stale. Here the
  transport drains the bus through the interface's ``_recv_internal`` (the interface
  contract ``BusABC.recv`` itself is built on) until the interface has nothing, applies
  the software filters itself, and hands every frame to the endpoint owning its id.
* On ``exosim`` no draining is needed: the bus calls the transport inside ``send()``
  (``add_listener(consume=True)``), so frames reach their endpoint at once, as before.

The exosim fast path (issue 18): a twin hands the bus a tick's frames in one call
(:meth:`CanEndpoint.send_frames`, ``(key, data)`` pairs), the transport takes them as
one batch (``SimBus.batch_listener``) and queues each at its owner as a *raw frame*
``(key, data, timestamp)`` instead of a ``can.Message``, and a driver takes its queue in
one call (:meth:`CanEndpoint.take`). ``recv`` still returns ``can.Message`` objects (a raw
frame is turned into the message exosim would have delivered), so every per-frame
consumer sees what it saw before; on every other interface ``send_frames`` sends frame by
frame and ``take`` is the ``recv`` loop, python-can's public API, as on the rig.

No thread: a python-can ``Notifier`` would run a thread beside the sim clock. Frames are
taken when an endpoint asks (``recv`` on an empty queue polls the transport), so a
driver's read at tick k sees exactly what was sent before it, on every interface.

In-process interfaces (``exosim``, ``virtual``) are scoped to the session
(``Transports.scope``): exosim by its ``scope`` argument, ``virtual`` by the channel name
``<channel>@<scope>``, so two sessions in one process never share a segment. On
``virtual`` the host and device transports of one channel are *peers*: polling one polls
the other, so a twin whose endpoint has a ``handler`` (the CiA 402 twin) answers an SDO
request while the driver waits for it, with no thread, as on exosim.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from typing import Any, Protocol, cast

import can
from can.typechecking import CanFilter

from exokit.device import TransportConfig
from exokit.errors import DeviceFault, ManifestError, TransportUnavailable
from exokit.transport import IN_PROCESS, Transports
from exokit_models.can_frames import ERROR_KEY, EXTENDED_KEY, ID_MASK, key_message

__all__ = [
    "ERROR_KEY",
    "EXTENDED_KEY",
    "ID_MASK",
    "IN_PROCESS",
    "CanEndpoint",
    "CanTransport",
    "RawFrame",
    "can_wire",
    "data_frame",
    "frame_key",
    "frame_message",
    "open_can_endpoint",
    "raw_frame",
]

#: ``(key, data, timestamp)``: a frame as the exosim fast path queues and ``take`` returns it
RawFrame = tuple[int, "bytes | bytearray", float]
_RX_QUEUE = 65536


def data_frame(arbitration_id: int, data: bytes | bytearray, extended: bool = False) -> can.Message:
    """``can.Message(arbitration_id=..., data=..., is_extended_id=...)`` of a classic data
    frame without the constructor's argument checks (:func:`~exokit_models.can_frames.key_message`
    of its key). The data are copied, so the caller may reuse its buffer."""
    return key_message(arbitration_id | EXTENDED_KEY if extended else arbitration_id, data)


Handler = Callable[[can.Message], None]


def frame_key(msg: can.Message) -> int:
    """The raw-frame key of a python-can message: its id, ``EXTENDED_KEY`` for an extended
    id, ``ERROR_KEY`` for an error frame."""
    key = msg.arbitration_id | EXTENDED_KEY if msg.is_extended_id else msg.arbitration_id
    return key | ERROR_KEY if msg.is_error_frame else key


def raw_frame(item: can.Message | RawFrame) -> RawFrame:
    """``item`` as a raw frame ``(key, data, timestamp)`` (a raw frame is returned as is)."""
    if type(item) is tuple:
        return item
    msg = cast(can.Message, item)
    return (frame_key(msg), msg.data, msg.timestamp)


def frame_message(item: RawFrame, channel: Any = None) -> can.Message:
    """The message exosim delivers for the raw frame ``item`` (a copy with its own data
    buffer, time-stamped, ``is_rx``)."""
    key, data, timestamp = item
    return key_message(key, data, timestamp, channel)


def can_wire(transport: TransportConfig) -> str:
    """``interface:channel``, the name of a wire in messages and claims."""
    return f"{transport.interface}:{transport.channel}"


def id_key(frame_id: int, extended: bool) -> int:
    """Dispatch key of a frame id (extended ids carry bit 29)."""
    return frame_id | EXTENDED_KEY if extended else frame_id


class CanEndpoint:
    """One device's end of a shared CAN bus: its ids, its receive queue, ``send``.

    The surface a driver or a canopen ``Network`` uses of a python-can bus: ``send``,
    ``recv``, ``state``, ``shutdown`` (which releases the endpoint, not the bus).
    """

    def __init__(self, transport: CanTransport, owner: str) -> None:
        self.transport = transport
        self.owner = owner
        self.keys: frozenset[int] = frozenset()
        self.everything = False
        #: frames for this device: messages, or raw frames of the exosim fast path
        self.queue: deque[can.Message | RawFrame] = deque(maxlen=_RX_QUEUE)
        self.handler: Handler | None = None
        self.frames_received = 0
        self.open = True

    # -- what a python-can bus offers ------------------------------------------------------
    @property
    def bus(self) -> can.BusABC:
        return self.transport.bus

    @property
    def state(self) -> can.BusState:
        return self.transport.bus.state

    @property
    def sim_channel(self) -> Any:
        """The exosim channel of the bus (None on other interfaces)."""
        return self.transport.sim_channel

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self.open:
            raise can.CanOperationError(
                f"{self.owner}: endpoint on {self.transport.wire} is closed"
            )
        self.transport.bus.send(msg, timeout)

    def send_frames(self, frames: list[tuple[int, bytes]], timeout: float | None = None) -> None:
        """Send classic data frames ``(key, data)`` (key: the id, ``| EXTENDED_KEY`` for
        an extended one; data: ``bytes``) in order: one call on exosim
        (``SimBus.send_frames``), frame by frame through ``send`` (with ``timeout``) on any
        other bus. Raises ``can.CanOperationError`` as ``send`` does (then none was sent on
        exosim)."""
        if not self.open:
            raise can.CanOperationError(
                f"{self.owner}: endpoint on {self.transport.wire} is closed"
            )
        bus = self.transport.bus
        if self.transport.sim_channel is not None:
            cast(Any, bus).send_frames(frames)
            return
        for key, data in frames:
            bus.send(key_message(key, data), timeout)

    def recv(self, timeout: float | None = 0.0) -> can.Message | None:
        """The oldest frame for this device; polls the bus (waiting at most ``timeout`` s
        on a real interface) when none is queued."""
        q = self.queue
        if not q:
            if self.transport._drain_bus is None and self.open:
                return None  # exosim: frames are queued inside send(), nothing to fetch
            if not self.open:
                raise can.CanOperationError(
                    f"{self.owner}: endpoint on {self.transport.wire} is closed"
                )
            self.transport.poll(timeout, self)
            if not q:
                return None
        item = q.popleft()
        if isinstance(item, tuple):
            return frame_message(item, self.transport.sim_name)
        return item

    def take(self, limit: int) -> list[RawFrame]:
        """At most ``limit`` of the oldest frames for this device, as raw frames
        ``(key, data, timestamp)`` in arrival order: the exosim fast path's batch read (one
        call, no message per frame). On another interface, ``recv(0.0)`` until it has
        nothing, so what a driver decodes is what the per-frame loop would have read."""
        if not self.open:
            raise can.CanOperationError(
                f"{self.owner}: endpoint on {self.transport.wire} is closed"
            )
        q = self.queue
        if self.transport._drain_bus is not None:
            out: list[RawFrame] = []
            for _ in range(limit):
                msg = self.recv(0.0)
                if msg is None:
                    break
                out.append(raw_frame(msg))
            return out
        if len(q) <= limit:
            items = list(q)
            q.clear()
        else:
            items = [q.popleft() for _ in range(limit)]
        for item in items:
            if type(item) is not tuple:
                return [raw_frame(i) for i in items]
        return cast(list[RawFrame], items)

    def poll(self, timeout: float | None = 0.0) -> int:
        """Take what the bus has now (handlers run, queues fill); frames for this endpoint."""
        before = self.frames_received
        self.transport.poll(timeout, None)
        return self.frames_received - before

    def clear(self) -> None:
        """Throw away every queued frame (a sensor that takes no commands)."""
        self.transport.poll(0.0, None)
        self.queue.clear()

    # -- ownership ---------------------------------------------------------------------------
    def claim(self, ids: Iterable[tuple[int, bool]] | None) -> None:
        """Own the frames of ``ids`` ((id, extended) pairs); ``None``: every frame."""
        self.transport.assign(
            self, None if ids is None else frozenset(id_key(i, e) for i, e in ids)
        )

    def shutdown(self) -> None:
        """Release this endpoint (the bus closes with its last endpoint)."""
        if self.open:
            self.open = False
            self.transport.detach(self)
            self.queue.clear()

    close = shutdown

    def _put(self, msg: can.Message | RawFrame) -> None:
        self.frames_received += 1
        h = self.handler
        if h is not None:
            h(frame_message(msg, self.transport.sim_name) if isinstance(msg, tuple) else msg)
        else:
            self.queue.append(msg)


class _SimBus(Protocol):
    """What the in-process sim bus (python-can interface ``exosim``, ``exokit_sim.simbus``)
    adds to ``can.BusABC``: frames pushed to a listener inside ``send``, bus-off callbacks."""

    on_bus_off: list[Callable[[], None]]
    batch_listener: Callable[[list[tuple[int, bytes]], float, str], None] | None

    def add_listener(self, fn: Callable[[can.Message], None], consume: bool = False) -> None: ...


class CanTransport:
    """The python-can bus of one ``(side, interface, channel)`` in a session."""

    def __init__(self, transports: Transports, side: str, transport: TransportConfig) -> None:
        self.transports = transports
        self.side = side
        self.interface = transport.interface
        self.channel = transport.channel
        self.wire = can_wire(transport)
        self.key = ("can", side, self.interface, str(self.channel))
        opts = transport.options()
        self.options = dict(opts)
        self._user_filters = "can_filters" in opts
        self.bus: can.BusABC = can.Bus(**transports.bus_args(self.interface, self.channel), **opts)
        self.sim_channel = getattr(self.bus, "sim_channel", None)
        #: the exosim channel's name (the ``channel`` of the messages it delivers), or None
        self.sim_name: str | None = None if self.sim_channel is None else self.sim_channel.name
        self.endpoints: list[CanEndpoint] = []
        self._owners: dict[int, CanEndpoint] = {}
        self._everything: tuple[CanEndpoint, ...] = ()
        self.frames_unclaimed = 0
        #: state the devices on this bus share, by key (the CANopen SYNC producer:
        #: ``exokit_drivers.canopen_sync``); it lives and dies with the bus
        self.services: dict[Any, Any] = {}
        self.peers: list[CanTransport] = []
        self._polling = False
        if self.sim_channel is not None:
            # exosim: frames arrive inside send(); bus-off discards what was not read
            sim_bus = cast(_SimBus, self.bus)  # (a bus with a sim_channel is exosim's)
            sim_bus.add_listener(self._dispatch, consume=True)
            sim_bus.batch_listener = self._dispatch_batch
            sim_bus.on_bus_off.append(self._discard)
            self._drain_bus: Callable[[], None] | None = None
        else:
            self._drain_bus = self._drain
        if self.interface == "virtual":
            for other in transports.find(
                lambda k: isinstance(k, tuple) and k[:1] == ("can",) and k[2:] == self.key[2:]
            ):
                other.peers.append(self)
                self.peers.append(other)

    # -- endpoints ---------------------------------------------------------------------------
    def attach(self, owner: str) -> CanEndpoint:
        ep = CanEndpoint(self, owner)
        self.endpoints.append(ep)
        self._refilter()
        return ep

    def detach(self, ep: CanEndpoint) -> None:
        if ep in self.endpoints:
            self.endpoints.remove(ep)
            for k in ep.keys:
                if self._owners.get(k) is ep:
                    del self._owners[k]
            self._everything = tuple(e for e in self._everything if e is not ep)
            self._refilter()
            self.transports.release(self.key)

    def assign(self, ep: CanEndpoint, keys: frozenset[int] | None) -> None:
        """Give ``ep`` the frames of ``keys`` (None: every frame, besides their owners)."""
        for k in ep.keys:
            if self._owners.get(k) is ep:
                del self._owners[k]
        if keys is None:
            ep.keys, ep.everything = frozenset(), True
            if ep not in self._everything:
                self._everything = (*self._everything, ep)
        else:
            for k in keys:
                other = self._owners.get(k)
                if other is not None and other is not ep:
                    raise DeviceFault(
                        ep.owner,
                        f"id 0x{k & ~EXTENDED_KEY:03X} on bus {self.wire} is "
                        f"owned by {other.owner!r} and {ep.owner!r}",
                    )
            ep.keys, ep.everything = keys, False
            self._everything = tuple(e for e in self._everything if e is not ep)
            for k in keys:
                self._owners[k] = ep
        self._refilter()

    def _refilter(self) -> None:
        """Acceptance filters: the union of the endpoints' ids (none if one takes all).

        exosim applies them at send time (a rejected frame is never copied) and SocketCAN
        in the kernel; ``virtual`` filters in software, which the dispatch does anyway."""
        if self._user_filters or self.interface == "virtual":
            return
        filters: list[CanFilter] | None
        if self._everything or not self.endpoints:
            filters = None
        else:
            filters = [
                {
                    "can_id": k & ~EXTENDED_KEY,
                    "can_mask": 0x1FFFFFFF if k & EXTENDED_KEY else 0x7FF,
                    "extended": bool(k & EXTENDED_KEY),
                }
                for k in sorted(self._owners)
            ]
            if not filters:  # every endpoint listens to nothing: pass one id nobody sends
                filters = [{"can_id": 0x7FF, "can_mask": 0x1FFFFFFF, "extended": True}]
        self.bus.set_filters(filters)

    # -- receiving ---------------------------------------------------------------------------
    def poll(self, timeout: float | None, waiting: CanEndpoint | None) -> None:
        """Drain the bus (and its in-process peers) into the endpoints; if ``waiting`` is
        still empty, wait up to ``timeout`` s for one frame (a real interface's SDO)."""
        if self._polling:
            return
        self._polling = True
        try:
            for peer in self.peers:
                peer._poll_once()
            self._poll_once()
            if (
                waiting is not None
                and not waiting.queue
                and timeout
                and self._drain_bus is not None
            ):
                msg = self.bus.recv(timeout)
                if msg is not None:
                    self._dispatch(msg)
                    self._poll_once()
        finally:
            self._polling = False

    def _poll_once(self) -> None:
        if self._drain_bus is not None:
            self._drain_bus()

    def _drain(self) -> None:
        """Everything the interface has now, software filters applied here."""
        bus = self.bus
        internal = bus._recv_internal
        matches = bus._matches_filters
        dispatch = self._dispatch
        while True:
            msg, filtered = internal(0.0)
            if msg is None:
                return
            if filtered or matches(msg):
                dispatch(msg)

    def _dispatch(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            for each in self.endpoints:
                each._put(msg)
            return
        key = msg.arbitration_id | EXTENDED_KEY if msg.is_extended_id else msg.arbitration_id
        ep = self._owners.get(key)
        if ep is not None:  # CanEndpoint._put, inlined (the per-frame path)
            ep.frames_received += 1
            h = ep.handler
            if h is None:
                ep.queue.append(msg)
            else:
                h(msg)
        elif not self._everything:
            self.frames_unclaimed += 1
            return
        for e in self._everything:
            if e is not ep:
                e._put(msg)

    def _dispatch_batch(self, frames: list[tuple[int, bytes]], now: float, channel: str) -> None:
        """exosim's batch (``SimBus.send_frames``): each frame to the endpoint owning its
        id as a raw frame ``(key, data, now)``, or as the message ``_dispatch`` would have
        had to a handler; the same counters and order as frame-by-frame ``_dispatch``."""
        owners = self._owners
        everything = self._everything
        for key, data in frames:
            ep = owners.get(key)
            if ep is not None:
                ep.frames_received += 1
                h = ep.handler
                if h is None:
                    ep.queue.append((key, data, now))
                else:
                    h(frame_message((key, data, now), channel))
            elif not everything:
                self.frames_unclaimed += 1
                continue
            for e in everything:
                if e is not ep:
                    e._put((key, data, now))

    def _discard(self) -> None:
        for ep in self.endpoints:
            ep.queue.clear()

    def close(self) -> None:
        for peer in self.peers:
            if self in peer.peers:
                peer.peers.remove(self)
        self.peers = []
        self.bus.shutdown()

    def stats(self) -> dict[str, Any]:
        return {
            "bus": self.wire,
            "side": self.side,
            "endpoints": [e.owner for e in self.endpoints],
            "frames_unclaimed": self.frames_unclaimed,
        }


def open_can_endpoint(
    transports: Transports, owner: str, transport: TransportConfig, side: str = "host"
) -> CanEndpoint:
    """``owner``'s endpoint on the session's bus for ``transport`` (opened by the first
    device on it). Opening errors are a ``TransportUnavailable`` fault of ``owner`` with
    what to check (bad input when it happens at configure, before anything is active); a
    device asking for the bus with other options than the device that opened it is bad
    input (one bus, one configuration)."""
    if transport.interface in (None, "none"):
        raise ManifestError(
            f"device {owner!r} speaks CAN and needs a CAN transport",
            path=f"devices.{owner}.transport.interface",
            expected="a python-can interface (socketcan, pcan, kvaser, virtual, exosim, ...)",
            found=repr(transport.interface),
        )
    key = ("can", side, transport.interface, str(transport.channel))

    def open_link() -> CanTransport:
        try:
            return CanTransport(transports, side, transport)
        except Exception as exc:  # python-can raises CanError, OSError, ValueError...
            raise TransportUnavailable(
                owner, f"cannot open bus {can_wire(transport)}: {exc}{_hint(transport)}"
            ) from exc

    link: CanTransport = transports.acquire(key, open_link)
    if link.options != transport.options():
        transports.release(key)
        raise ManifestError(
            f"device {owner!r} opens bus {link.wire} with other options than the device "
            f"that opened it ({', '.join(e.owner for e in link.endpoints)})",
            path=f"devices.{owner}.transport",
            expected=repr(link.options),
            found=repr(transport.options()),
        )
    return link.attach(owner)


def _hint(t: TransportConfig) -> str:
    """What to check when a bus does not open (no SocketCAN, ``can0`` down, no vendor
    library): python-can's own texts are terse."""
    if t.interface == "socketcan":
        return (
            f" (is SocketCAN available and {t.channel} up? `ip link show {t.channel}`; "
            "without the rig, run the manifest's *_sim.yaml variant)"
        )
    return f" (is the {t.interface} interface installed and connected?)"
