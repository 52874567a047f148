"""exosim: a fast, deterministic, in-process python-can interface for simulated rigs.

Open it as any python-can bus (the ``can.interface`` entry point ``exosim`` names
:class:`SimBus`)::

    bus = can.Bus(interface="exosim", channel="elbow")

Why not python-can's ``virtual`` interface: ``virtual`` deep-copies every frame into a
thread-safe ``queue.Queue`` per receiver, stamps it with the wall clock and blocks in
``recv(timeout)``. A simulated session runs as fast as the CPU allows on virtual time, in
one thread, and must be reproducible, so exosim instead

* stamps ``msg.timestamp`` with the channel's *simulated* time :attr:`SimChannel.now`
  (set by the world every step: :func:`set_time`, or ``channel(name).now = t``);
* appends one cheap copy of each sent frame to the ``collections.deque`` of every OTHER
  bus on the channel (and to its own with ``receive_own_messages=True``), in the order
  the buses were opened; acceptance filters (``can_filters``) are applied at send time,
  before the copy, so a bus whose filters reject a frame costs one set lookup (filters
  that each name one exact id are kept as a set of ids);
* never blocks and never waits: :meth:`SimBus.recv` pops one frame or returns ``None``
  at once, whatever ``timeout`` says, because no other thread could ever fill the queue
  while the caller waits (simulated time does not move during a recv);
* has no threads and no locks (a session is single-threaded on the sim clock).

Hooks a twin (or a CANopen helper) needs
----------------------------------------
* Channel listeners, ``channel(name).add_listener(fn)``: ``fn(msg)`` is called
  synchronously inside ``send()`` for every frame sent on the channel, after the frame
  was queued at every receiver, so a twin can answer an SDO request before the
  requester's ``send()`` returns. ``fn`` may itself send (nested sends are fine); an
  exception raised by ``fn`` propagates out of the sender's ``send()`` (loud, not lost).
  The frame passed to channel listeners is shared by all of them: do not mutate it.
* Per-bus listeners, ``bus.add_listener(fn, consume=False)``: ``fn(msg)`` is called with
  the copy delivered to *this* bus (after its filters); ``consume=True`` means the frame
  is handed only to the listener and not queued (e.g. feed ``canopen.Network.notify``
  without a Notifier thread).

The batch: frames without per-frame messages
--------------------------------------------
:meth:`SimBus.send_frames` sends a list of ``(key, data)`` frames at once (``key`` the id,
with bit 29 set for an extended id; ``data`` immutable ``bytes``), exactly as many
:meth:`SimBus.send` calls in a row would, in order. A bus whose only consumer takes
batches (``bus.batch_listener = fn``, the session's CAN transport) gets
``fn(frames, now, channel_name)`` once per batch with the frames its filters accept and
builds no ``can.Message``; every other bus on the channel (a test's raw bus, a bus with
per-frame listeners or without exact-id filters) and every channel listener gets the
same copies :meth:`SimBus.send` would give it, so what they see does not change.

Fault injection and bookkeeping
-------------------------------
* :meth:`SimChannel.set_bus_off`: while the channel is bus-off every ``send()`` raises
  ``can.CanOperationError`` and ``recv()`` returns ``None`` (queued frames are discarded on
  entering bus-off, as a controller that left the bus has nothing to hand over);
  ``bus.state`` reports ``can.BusState.ERROR``.
* Counters: :attr:`SimChannel.frames_sent`, :attr:`SimChannel.frames_delivered`,
  :attr:`SimChannel.frames_dropped` (receive-queue overflow, oldest frame dropped),
  per bus :attr:`SimBus.tx_count` / :attr:`SimBus.rx_count`.
* :func:`reset_channels` forgets every channel (test isolation). Buses opened before a
  reset stay attached to their old channel object and no longer see buses opened after it.

Sessions
--------
A channel belongs to a *scope* (``SimBus(channel="elbow", scope="session-3")``; default
``None``, the process-wide scope of tests and scripts): the same name in two scopes is two
segments, so two simulated sessions in one process (a gymnasium vector environment) never
hear each other. A session's transport service passes its own scope.

Public API (kept stable; other modules rely on it): :class:`SimBus`, :class:`SimChannel`,
:func:`channel`, :func:`channels`, :func:`set_time`, :func:`reset_channels`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from can import BusABC, BusState, CanOperationError, Message

from exokit_models.can_frames import EXTENDED_KEY, ID_MASK, key_message

__all__ = ["SimBus", "SimChannel", "channel", "channels", "reset_channels", "set_time"]

Listener = Callable[[Message], None]

#: Default receive-queue capacity per bus (frames); the oldest frame is dropped beyond it.
DEFAULT_RX_QUEUE = 65536

_new_message = Message.__new__
_ALL_STD = 0x7FF


def _exact_ids(filters: Any) -> frozenset[int] | None:
    """The ids (extended ones with bit 29 set) a filter list accepts, if every filter names
    exactly one id; ``None`` when some filter has a wider mask (then python-can's generic
    ``_matches_filters`` decides) or there are no filters."""
    if not filters:
        return None
    keys: set[int] = set()
    for f in filters:
        can_id, mask = int(f["can_id"]), int(f["can_mask"])
        ext = f.get("extended")
        if mask & ID_MASK == ID_MASK:
            cid = can_id & ID_MASK
            if ext is None:
                if cid <= _ALL_STD:
                    keys.add(cid)
                keys.add(cid | EXTENDED_KEY)
            elif ext:
                keys.add(cid | EXTENDED_KEY)
            elif cid <= _ALL_STD:
                keys.add(cid)
        elif ext is False and mask & _ALL_STD == _ALL_STD and can_id & ~_ALL_STD & mask == 0:
            keys.add(can_id & _ALL_STD)  # a standard frame's id has only 11 bits
        else:
            return None
    return frozenset(keys)


def _copy(msg: Message, timestamp: float, channel: Any, is_rx: bool) -> Message:
    """A copy of ``msg`` with its own data buffer (cheaper than ``deepcopy``)."""
    m = _new_message(Message)
    m.timestamp = timestamp
    m.arbitration_id = msg.arbitration_id
    m.is_extended_id = msg.is_extended_id
    m.is_remote_frame = msg.is_remote_frame
    m.is_error_frame = msg.is_error_frame
    m.channel = channel
    m.dlc = msg.dlc
    m.data = bytearray(msg.data)
    m.is_fd = msg.is_fd
    m.is_rx = is_rx
    m.bitrate_switch = msg.bitrate_switch
    m.error_state_indicator = msg.error_state_indicator
    return m


class SimChannel:
    """One simulated CAN segment: the buses on it, its simulated time and its faults.

    ``now`` (s) is the simulated time stamped on every frame sent on this channel; the
    world sets it each step. Obtain channels with :func:`channel` rather than directly.
    """

    __slots__ = (
        "_listeners",
        "bus_off",
        "buses",
        "frames_delivered",
        "frames_dropped",
        "frames_sent",
        "name",
        "now",
    )

    def __init__(self, name: str) -> None:
        self.name = name
        self.now = 0.0
        self.buses: list[SimBus] = []
        self._listeners: tuple[Listener, ...] = ()
        self.bus_off = False
        self.frames_sent = 0
        self.frames_delivered = 0
        self.frames_dropped = 0

    # -- listeners ------------------------------------------------------------------------
    def add_listener(self, fn: Listener) -> None:
        """Call ``fn(msg)`` synchronously inside ``send()`` for every frame on the channel."""
        if not callable(fn):
            raise TypeError(
                f"exosim channel {self.name!r}: listener must be callable, "
                f"found {type(fn).__name__}"
            )
        self._listeners = (*self._listeners, fn)

    def remove_listener(self, fn: Listener) -> None:
        """Stop calling ``fn``; a listener that is not registered is ignored."""
        self._listeners = tuple(f for f in self._listeners if f != fn)

    @property
    def listeners(self) -> tuple[Listener, ...]:
        return self._listeners

    # -- faults ---------------------------------------------------------------------------
    def set_bus_off(self, off: bool = True) -> None:
        """Enter (``True``) or leave (``False``) bus-off; entering discards queued frames."""
        if off and not self.bus_off:
            for bus in self.buses:
                bus._queue.clear()
                for fn in bus.on_bus_off:
                    fn()
        self.bus_off = bool(off)

    def stats(self) -> dict[str, Any]:
        """Counters of this channel, for summaries and tests."""
        return {
            "name": self.name,
            "now": self.now,
            "buses": len(self.buses),
            "frames_sent": self.frames_sent,
            "frames_delivered": self.frames_delivered,
            "frames_dropped": self.frames_dropped,
            "bus_off": self.bus_off,
        }

    def __repr__(self) -> str:
        return (
            f"SimChannel({self.name!r}, now={self.now}, buses={len(self.buses)}, "
            f"sent={self.frames_sent}, bus_off={self.bus_off})"
        )


_channels: dict[tuple[str | None, str], SimChannel] = {}


def _key(name: Any) -> str:
    if name is None:
        return "exosim"
    return str(name)


def channel(name: Any, scope: str | None = None) -> SimChannel:
    """The channel called ``name`` in ``scope`` (created on first use). ``0`` and ``"0"``
    are the same."""
    key = _key(name)
    ch = _channels.get((scope, key))
    if ch is None:
        ch = _channels[(scope, key)] = SimChannel(key)
    return ch


_get_channel = channel  # SimBus's ``channel`` argument shadows the function


def channels() -> dict[str, SimChannel]:
    """Every channel that exists now, by name (``name@scope`` for a session's channels)."""
    return {(k if sc is None else f"{k}@{sc}"): ch for (sc, k), ch in _channels.items()}


def set_time(now: float, name: Any = None, scope: str | None = None) -> None:
    """Set the simulated time (s) of one channel, or of every channel of ``scope`` when
    ``name`` is None."""
    if name is not None:
        channel(name, scope).now = now
        return
    for (sc, _), ch in _channels.items():
        if sc == scope:
            ch.now = now


def reset_channels() -> None:
    """Forget every channel (isolation between tests and sessions)."""
    _channels.clear()


class SimBus(BusABC):
    """A python-can bus on an exosim channel: deterministic, in-process, never blocks.

    ``SimBus(channel="elbow", receive_own_messages=False, rx_queue_size=65536,
    can_filters=None, scope=None, **kwargs)``; other keyword arguments a manifest passes for real
    interfaces (``bitrate``, ...) are accepted and ignored.
    """

    def __init__(
        self,
        channel: Any = "exosim",
        receive_own_messages: bool = False,
        rx_queue_size: int = DEFAULT_RX_QUEUE,
        can_filters: Any = None,
        scope: str | None = None,
        **kwargs: Any,
    ) -> None:
        if int(rx_queue_size) <= 0:
            raise ValueError(
                f"exosim: rx_queue_size must be a positive number of frames, "
                f"found {rx_queue_size!r}"
            )
        ch = _get_channel(channel, scope)
        self.scope = scope
        self.sim_channel: SimChannel = ch
        self.channel_id = ch.name
        self.channel_info = f"exosim channel {ch.name!r}"
        self.receive_own_messages = bool(receive_own_messages)
        self._queue: deque[Message] = deque(maxlen=int(rx_queue_size))
        self._maxlen = int(rx_queue_size)
        self._bus_listeners: list[tuple[Listener, bool]] = []
        #: ``fn(frames, now, channel)``: takes every frame delivered to this bus in
        #: batches of ``(key, data)`` (see :meth:`send_frames`); it must also consume
        #: the per-frame copies (a consuming per-bus listener), which ``send`` gives it
        self.batch_listener: Callable[[list[tuple[int, bytes]], float, str], None] | None = None
        #: called when the channel enters bus-off (a consuming listener's own queues)
        self.on_bus_off: list[Callable[[], None]] = []
        self._accept: frozenset[int] | None = None
        self._open = True
        self.tx_count = 0
        self.rx_count = 0
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)
        ch.buses.append(self)

    # -- sending --------------------------------------------------------------------------
    def send(self, msg: Message, timeout: float | None = None) -> None:
        """Deliver ``msg`` to every other bus on the channel now; never blocks."""
        if not self._open:
            raise CanOperationError(f"{self.channel_info}: cannot send on a closed bus")
        ch = self.sim_channel
        if ch.bus_off:
            raise CanOperationError(
                f"{self.channel_info}: bus-off, frame 0x{msg.arbitration_id:X} not sent"
            )
        now = ch.now
        name = ch.name
        own = self.receive_own_messages
        key = msg.arbitration_id | EXTENDED_KEY if msg.is_extended_id else msg.arbitration_id
        delivered = 0
        for bus in ch.buses:
            if bus is self and not own:
                continue
            acc = bus._accept
            if acc is not None:
                if key not in acc:
                    continue
            elif bus._filters is not None and not bus._matches_filters(msg):
                continue
            bus._deliver(_copy(msg, now, name, bus is not self))
            delivered += 1
        self.tx_count += 1
        ch.frames_sent += 1
        ch.frames_delivered += delivered
        if ch._listeners:
            seen = _copy(msg, now, name, False)
            for fn in ch._listeners:
                fn(seen)

    def _deliver(self, m: Message) -> None:
        """Hand a copy sent on the channel to this bus: its listeners, else its queue."""
        self.rx_count += 1
        consumed = False
        for fn, consume in self._bus_listeners:
            fn(m)
            consumed = consumed or consume
        if not consumed:
            q = self._queue
            if len(q) == self._maxlen:
                self.sim_channel.frames_dropped += 1
            q.append(m)

    def send_frames(self, frames: list[tuple[int, bytes]]) -> None:
        """Send ``frames`` (``(key, data)``: id with bit 29 for an extended one, payload of
        at most 8 bytes) in order, as that many :meth:`send` calls of classic data frames
        would: same filters, queues, counters, listeners and time stamp. A bus with a
        :attr:`batch_listener` and exact-id filters gets one call with the frames it
        accepts; every other receiver gets its per-frame copies. Raises like :meth:`send`
        (closed bus, bus-off) before anything is sent."""
        if not self._open:
            raise CanOperationError(f"{self.channel_info}: cannot send on a closed bus")
        ch = self.sim_channel
        if ch.bus_off:
            raise CanOperationError(
                f"{self.channel_info}: bus-off, frame 0x{frames[0][0] & ID_MASK:X} not sent"
                if frames
                else f"{self.channel_info}: bus-off"
            )
        if not frames:
            return
        if ch._listeners or self.receive_own_messages:
            for key, data in frames:  # receivers that need messages: the per-frame path
                self.send(key_message(key, data, is_rx=False))
            return
        now = ch.now
        name = ch.name
        delivered = 0
        for bus in ch.buses:
            if bus is self:
                continue
            fn = bus.batch_listener
            acc = bus._accept
            if fn is not None and (acc is not None or bus._filters is None):
                mine = frames if acc is None else [f for f in frames if f[0] in acc]
                if mine:
                    delivered += len(mine)
                    bus.rx_count += len(mine)
                    fn(mine, now, name)
                continue
            for key, data in frames:  # this bus gets what send() would give it
                if acc is not None and key not in acc:
                    continue
                msg = key_message(key, data, now, name)
                if acc is None and bus._filters is not None and not bus._matches_filters(msg):
                    continue
                bus._deliver(msg)
                delivered += 1
        n = len(frames)
        self.tx_count += n
        ch.frames_sent += n
        ch.frames_delivered += delivered

    # -- receiving ------------------------------------------------------------------------
    def recv(self, timeout: float | None = None) -> Message | None:
        """The oldest queued frame, or ``None`` at once when there is none (never waits);
        on a closed bus ``can.CanOperationError``, as python-can's ``virtual``."""
        if not self._open:
            raise CanOperationError(f"{self.channel_info}: cannot receive on a closed bus")
        q = self._queue
        if q and not self.sim_channel.bus_off:
            return q.popleft()
        return None

    def _recv_internal(self, timeout: float | None) -> tuple[Message | None, bool]:
        if not self._open:
            raise CanOperationError(f"{self.channel_info}: cannot receive on a closed bus")
        q = self._queue
        if q and not self.sim_channel.bus_off:
            return q.popleft(), True  # filters were applied at send time
        return None, True

    def _apply_filters(self, filters: Any) -> None:
        """Filters are applied in ``send`` (no kernel to hand them to); precompute the set
        of exact ids for the common case of one filter per id."""
        self._accept = _exact_ids(filters)

    @property
    def pending(self) -> int:
        """Frames waiting in this bus's receive queue."""
        return len(self._queue)

    def add_listener(self, fn: Listener, consume: bool = False) -> None:
        """Call ``fn(msg)`` with every frame delivered to this bus (synchronously, in send).

        With ``consume=True`` the frame is not queued as well.
        """
        if not callable(fn):
            raise TypeError(
                f"{self.channel_info}: listener must be callable, found {type(fn).__name__}"
            )
        self._bus_listeners.append((fn, bool(consume)))

    def remove_listener(self, fn: Listener) -> None:
        self._bus_listeners = [(f, c) for f, c in self._bus_listeners if f != fn]

    # -- state ----------------------------------------------------------------------------
    @property
    def state(self) -> BusState:
        return BusState.ERROR if self.sim_channel.bus_off else BusState.ACTIVE

    @state.setter
    def state(self, new_state: BusState) -> None:
        raise NotImplementedError(
            "exosim: set the channel state with exokit_sim.simbus.channel(name).set_bus_off()"
        )

    def flush_tx_buffer(self) -> None:
        """Nothing to flush: frames are delivered inside ``send()``."""

    def shutdown(self) -> None:
        if self._open:
            self._open = False
            buses = self.sim_channel.buses
            if self in buses:
                buses.remove(self)
            self._queue.clear()
        super().shutdown()

    @staticmethod
    def _detect_available_configs() -> list[dict[str, Any]]:
        return [{"interface": "exosim", "channel": name} for sc, name in _channels if sc is None]
