"""The twin bases: a simulated device on the far side of its driver's transport.

A twin speaks exactly what its real device speaks, on the same wire its driver opens
(``exosim`` in a sim session, ``virtual`` in some tests, a loopback UDP socket for a UDP
device), so the driver cannot tell it from hardware (DESIGN.md "Devices: drivers and
twins"). The world builds one twin per device binding and steps it before the device read
stage of every base tick.

:class:`Twin` knows no wire: it holds the parameters, the fault schedule and the sample
clock, and gets its endpoint from :meth:`Twin.open_endpoint`, which a subclass implements
with the session's transport service (``binding.transports``, an
:class:`exokit.transport.Transports`). :class:`CanTwin` is that for CAN (one bus per
channel for all twins, frames dispatched by id, see ``exokit_drivers.can_transport``); a
twin of a non-CAN device (the UDP force sensor of ``examples/exokit-example-udp-force``)
subclasses :class:`Twin` with an endpoint of its own kind.

Contract used by the world (stable API)
---------------------------------------
``Twin.build(binding, rng, io)`` (or ``Twin(binding, rng, io)``, which keeps the bus
open if the constructor fails)
    ``binding`` is the :class:`exokit.world.DeviceBinding` of the device (its ``params`` are
    the *driver's* manifest parameters, so the twin can use the same DBC and names; its
    ``twin`` dict is the manifest section ``sim.twins.<device>``, validated against the
    twin's pydantic ``Params`` except for the key ``faults``), ``rng`` a seeded
    ``numpy.random.Generator`` (the only source of randomness), ``io`` a :class:`TwinIO`.
    The twin takes its end of the device's wire from the session's transport service
    (``binding.transports``) in :meth:`Twin.open_endpoint`, so it never opens a bus or a
    socket of its own accord; outside a session it gets a service of its own on the
    process-wide channels.
``twin.step(dt, now)``
    Advance to simulated time ``now`` (s). The base sets the exosim channel time, applies
    the fault schedule, then calls the subclass's :meth:`Twin.update` (consume command
    frames, send the frames that are due at the device rate).
``twin.inject(kind, duration=None, **kw)``
    Start fault ``kind`` now (``duration`` s, or until :meth:`Twin.clear`).
``twin.close()``
    Release the bus (and leave bus-off if this twin entered it).

Fault kinds (``FAULT_KINDS``); a twin lists those that apply in ``fault_kinds`` and any
other kind is refused with a :class:`exokit.errors.ManifestError`:

* ``dropout``     the device stops sending (handled here: :meth:`Twin.send` drops frames);
* ``stuck``       the device keeps sending its last payload, E2E counter and CRC still
                  fresh, i.e. a stale value (subclasses freeze their payload);
* ``nan``         the device sends its "signal not available" raw code (each DBC reserves
                  one with VAL_ ... "SNA") or NaN where the encoding is a float;
* ``noise_burst`` extra zero-mean noise, kw ``amplitude`` (units: see each twin's docstring);
* ``liftoff``     EMG electrode lift-off: the ADC input saturates at its rail;
* ``bus_off``     the whole channel goes bus-off (exosim only; handled here);
* ``stuck_valve`` the valve's output pressure freezes whatever the command.

Scheduled faults come from ``binding.twin["faults"]``: a list of
``{kind: dropout, at: 2.0, duration: 0.5, ...}`` (``duration`` omitted = permanent, other
keys are passed to the fault as keyword arguments). The times are finite seconds, and the
other keys are those the twin's ``fault_keywords`` lists for that kind (finite numbers), so a
misspelt ``amplitud:`` is an error, not a fault at its default strength.

Writing a CAN twin: subclass :class:`CanTwin` (or, for a DBC device,
:class:`exokit_sim.twin_dbc.DbcTwin`), set ``driver`` (the driver ``plugin_name`` it
mirrors), ``fault_kinds`` and optionally ``Params``; implement ``update(dt, now)`` using
:meth:`CanTwin.recv_all`, :meth:`Twin.due` and :meth:`CanTwin.send`; query faults with
:meth:`Twin.fault` (the active fault's keyword arguments, or ``None``). A twin on another
wire subclasses :class:`Twin` and implements :meth:`Twin.open_endpoint` and
:meth:`Twin.close_endpoint`.
"""

from __future__ import annotations

import difflib
import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import can
import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from exokit.component import first_non_finite
from exokit.errors import ManifestError
from exokit.transport import Transports
from exokit.world import DeviceBinding
from exokit_drivers.can_transport import CanEndpoint, data_frame, open_can_endpoint

__all__ = ["FAULT_KINDS", "CanTwin", "NoTwinParams", "Twin", "TwinIO", "twin_classes"]

FAULT_KINDS = ("dropout", "stuck", "nan", "noise_burst", "liftoff", "bus_off", "stuck_valve")

#: Tolerance (s) when deciding whether a frame is due, against float round-off.
_EPS = 1e-9


@dataclass
class TwinIO:
    """The twin's link to the physics: closures the world builds over its pymunk bodies.

    ``measure()`` returns the physical quantity in SI units (for the EMG twin
    ``measure(n)`` returns the next ``n`` samples, shape ``(n, channels)``, in V);
    ``actuate(value)`` pushes the twin's physical output (e.g. valve pressure in MPa).
    """

    measure: Callable[..., Any] | None = None
    actuate: Callable[[Any], None] | None = None


class NoTwinParams(BaseModel):
    """Parameters of a twin that takes none (besides ``faults``)."""

    model_config = ConfigDict(extra="forbid")


@dataclass
class _Scheduled:
    kind: str
    at: float
    duration: float | None
    kw: dict[str, Any]
    started: bool = False
    ended: bool = False


class Twin:
    """Base class of device twins, on any wire; see the module docstring for the contract."""

    driver: ClassVar[str] = ""
    fault_kinds: ClassVar[frozenset[str]] = frozenset({"dropout"})
    #: Keyword arguments each fault kind takes (a kind not listed takes none).
    fault_keywords: ClassVar[dict[str, frozenset[str]]] = {"noise_burst": frozenset({"amplitude"})}
    Params: ClassVar[type[BaseModel]] = NoTwinParams

    def __init__(self, binding: DeviceBinding, rng: np.random.Generator, io: TwinIO) -> None:
        self.binding = binding
        self.name = binding.name
        self.rate = float(binding.rate)
        if not self.rate > 0:
            raise ManifestError(
                f"device {binding.name!r}: twin needs a positive rate",
                path=f"devices.{binding.name}.rate",
                expected="> 0 Hz",
                found=repr(binding.rate),
            )
        self.rng = rng
        self.io = io
        section = dict(binding.twin or {})
        faults = section.pop("faults", None) or []
        try:
            self.params = self.Params.model_validate(section)
        except ValidationError as exc:
            raise ManifestError(
                f"twin of device {binding.name!r} ({type(self).__name__}): invalid parameters:"
                f" {_first_error(exc)}",
                path=f"sim.twins.{binding.name}",
            ) from None
        bad = first_non_finite(self.params)
        if bad is not None:
            raise ManifestError(
                "not a finite number",
                path=".".join(map(str, ("sim.twins", binding.name, *bad[0]))),
                expected="a finite number",
                found=repr(bad[1]),
            )
        self._schedule = [self._parse_fault(i, f) for i, f in enumerate(faults)]
        self._active: dict[str, tuple[float | None, dict[str, Any]]] = {}
        self._entered_bus_off = False
        self.now = 0.0
        self._tx_index: int | None = None  # next frame index of the default schedule
        self.frames_sent = 0
        self.frames_suppressed = 0
        #: a simulated channel whose clock :meth:`step` sets (exosim), None on other wires
        self._sim: Any = None
        #: the device's end of the wire, from the session's transport service
        self.endpoint: Any = self.open_endpoint(binding.transports or Transports(scope=None))

    @classmethod
    def build(cls, binding: DeviceBinding, rng: np.random.Generator, io: TwinIO) -> Twin:
        """Construct a twin; if its constructor raises after the base opened the bus (bad
        twin parameters, a missing EDS), release the bus before the error propagates."""
        twin = cls.__new__(cls)
        try:
            twin.__init__(binding, rng, io)
        except BaseException:
            if getattr(twin, "endpoint", None) is not None:
                twin.close_endpoint()
            raise
        return twin

    # -- the wire (subclasses) -------------------------------------------------------------
    def open_endpoint(self, transports: Transports) -> Any:
        """Subclass hook: the device's end of its wire, taken from ``transports`` (the
        session's service; see :class:`exokit.transport.Transports`) for
        ``self.binding.transport``. Raise a ManifestError for a transport it cannot serve."""
        raise NotImplementedError(f"{type(self).__name__} must implement open_endpoint()")

    def close_endpoint(self) -> None:
        """Subclass hook: release the endpoint :meth:`open_endpoint` returned."""

    def transport_fault(self, kind: str, active: bool) -> None:
        """Subclass hook: start or end a fault of the wire itself (``bus_off`` on CAN)."""
        raise ManifestError(
            f"twin of device {self.name!r}: fault {kind!r} does not apply to its wire",
            path=f"sim.twins.{self.name}.faults",
        )

    @property
    def silent(self) -> bool:
        """The device sends nothing now (a ``dropout``)."""
        return "dropout" in self._active

    # -- world-facing API -----------------------------------------------------------------
    def step(self, dt: float, now: float) -> None:
        """Advance the twin to simulated time ``now`` (s); ``dt`` (s) since the last step."""
        self.now = now
        if self._sim is not None:
            self._sim.now = now
        if self._schedule:
            self._run_schedule(now)
        if self._active:
            self._expire(now)
        self.update(dt, now)

    def inject(self, kind: str, duration: float | None = None, **kw: Any) -> None:
        """Start fault ``kind`` now, for ``duration`` s (None: until :meth:`clear`)."""
        self._check_kind(kind, where=f"inject({kind!r})")
        self._check_keywords(kind, kw, where=f"inject({kind!r})")
        until = None if duration is None else self.now + float(duration)
        self._active[kind] = (until, dict(kw))
        if kind == "bus_off":
            self.transport_fault(kind, True)
        self.on_fault(kind, True, kw)

    def clear(self, kind: str | None = None) -> None:
        """End fault ``kind`` (or every active fault)."""
        kinds = list(self._active) if kind is None else [kind]
        for k in kinds:
            if k in self._active:
                _, kw = self._active.pop(k)
                if k == "bus_off":
                    self.transport_fault(k, False)
                self.on_fault(k, False, kw)

    def close(self) -> None:
        """Release the endpoint (a CAN twin also leaves bus-off if it entered it)."""
        self.close_endpoint()

    # -- for subclasses -------------------------------------------------------------------
    def update(self, dt: float, now: float) -> None:
        """Subclass hook: consume commands, send due frames (faults are already applied)."""
        raise NotImplementedError(f"{type(self).__name__} must implement update(dt, now)")

    def on_fault(self, kind: str, active: bool, kw: dict[str, Any]) -> None:
        """Subclass hook called when a fault starts (``active``) or ends."""

    def fault(self, kind: str) -> dict[str, Any] | None:
        """Keyword arguments of the active fault ``kind``, or ``None`` when it is not active."""
        entry = self._active.get(kind)
        return None if entry is None else entry[1]

    @property
    def active_faults(self) -> tuple[str, ...]:
        return tuple(self._active)

    def due(self, now: float, rate: float | None = None) -> int:
        """How many frames of the default schedule (frame i due at i / rate) are due by ``now``.

        The schedule starts with one frame at the first call; the count is consumed, so
        call it once per ``update``. ``rate`` defaults to the device rate (Hz).
        """
        r = self.rate if rate is None else rate
        last = math.floor(now * r + _EPS * r)
        if self._tx_index is None:
            self._tx_index = last
        n = last + 1 - self._tx_index
        if n <= 0:
            return 0
        self._tx_index = last + 1
        return n

    # -- internals ------------------------------------------------------------------------
    def _check_kind(self, kind: str, where: str) -> None:
        if kind not in self.fault_kinds:
            known = "" if kind in FAULT_KINDS else f" (not a fault kind; kinds: {FAULT_KINDS})"
            raise ManifestError(
                f"twin of device {self.name!r} ({type(self).__name__}): fault {kind!r} does "
                f"not apply to this device{known}",
                path=where,
                expected=f"one of {sorted(self.fault_kinds)}",
                found=repr(kind),
            )

    def _check_keywords(self, kind: str, kw: dict[str, Any], where: str) -> None:
        """Every keyword is one ``kind`` takes on this twin, with a finite number."""
        known = self.fault_keywords.get(kind, frozenset())
        for key, value in kw.items():
            if key not in known:
                close = difflib.get_close_matches(str(key), sorted(known), n=3, cutoff=0.6)
                raise ManifestError(
                    f"unknown keyword {key!r} for fault {kind!r} of device {self.name!r} "
                    f"({type(self).__name__})",
                    path=f"{where}.{key}",
                    expected=("one of kind, at, duration, " + ", ".join(sorted(known))),
                    hint=("did you mean " + " or ".join(map(repr, close)) + "?") if close else None,
                )
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not math.isfinite(value)
            ):
                raise ManifestError(
                    f"fault keyword {key!r} must be a finite number",
                    path=f"{where}.{key}",
                    expected="a finite number",
                    found=_kind_of(value),
                )

    def _parse_fault(self, i: int, spec: Any) -> _Scheduled:
        where = f"sim.twins.{self.name}.faults[{i}]"
        if not isinstance(spec, dict) or "kind" not in spec or "at" not in spec:
            raise ManifestError(
                "a scheduled fault needs a kind and a start time",
                path=where,
                expected="a mapping {kind: ..., at: <s>, duration: <s>}",
                found=repr(spec),
            )
        kw = dict(spec)
        kind = kw.pop("kind")
        self._check_kind(kind, where=f"{where}.kind")
        try:
            at = float(kw.pop("at"))
            dur = kw.pop("duration", None)
            dur = None if dur is None else float(dur)
        except (TypeError, ValueError):
            raise ManifestError(
                "fault times must be numbers of seconds",
                path=where,
                expected="at: <s>, duration: <s>",
                found=repr(spec),
            ) from None
        for key, value in (("at", at), ("duration", dur)):
            if value is not None and not math.isfinite(value):
                raise ManifestError(
                    "fault times must be finite",
                    path=f"{where}.{key}",
                    expected="a finite number of seconds",
                    found=repr(value),
                )
        if at < 0 or (dur is not None and dur <= 0):
            raise ManifestError(
                "fault times out of range",
                path=where,
                expected="at >= 0 and duration > 0",
                found=repr(spec),
            )
        self._check_keywords(kind, kw, where)
        return _Scheduled(kind, at, dur, kw)

    def _run_schedule(self, now: float) -> None:
        for s in self._schedule:
            if not s.started and now + _EPS >= s.at:
                s.started = True
                until = None if s.duration is None else s.at + s.duration
                self._active[s.kind] = (until, dict(s.kw))
                if s.kind == "bus_off":
                    self.transport_fault(s.kind, True)
                self.on_fault(s.kind, True, s.kw)
        self._schedule = [s for s in self._schedule if not s.started]

    def _expire(self, now: float) -> None:
        for kind, (until, _) in list(self._active.items()):
            if until is not None and now + _EPS >= until:
                self.clear(kind)


class CanTwin(Twin):
    """A twin on a CAN wire: its endpoint is the device side of the session's bus of the
    device's ``(interface, channel)`` (``exokit_drivers.can_transport``), frames
    dispatched by id; adds ``bus_off`` (exosim only), :meth:`send`, :meth:`send_frames`
    (a tick's frames in one call: the exosim fast path) and :meth:`recv_all`."""

    fault_kinds: ClassVar[frozenset[str]] = frozenset({"dropout", "bus_off"})

    def open_endpoint(self, transports: Transports) -> CanEndpoint:
        binding = self.binding
        iface = binding.transport.interface
        if iface in (None, "none"):
            raise ManifestError(
                f"device {binding.name!r}: a CAN twin needs a CAN transport",
                path=f"devices.{binding.name}.transport.interface",
                expected="a python-can interface (exosim, virtual, ...)",
                found=repr(iface),
            )
        #: the device's end of the bus (listens to nothing until a subclass claims ids)
        self.bus: CanEndpoint = open_can_endpoint(
            transports, binding.name, binding.transport, side="device"
        )
        self.bus.claim(())
        self._sim = self.bus.sim_channel
        # exosim's receive queue, for discard_rx (in bus-off it is empty: entering clears it)
        self._rxq = self.bus.queue if self._sim is not None else None
        return self.bus

    def close_endpoint(self) -> None:
        """Leave bus-off if this twin entered it, then release the bus."""
        if self._entered_bus_off:
            self._set_bus_off(False)
        self.bus.shutdown()

    def transport_fault(self, kind: str, active: bool) -> None:
        self._set_bus_off(active)

    def send(self, arbitration_id: int, data: bytes | bytearray, extended: bool = False) -> bool:
        """Send one frame unless the device is silent (dropout, bus-off); True if sent."""
        if "dropout" in self._active or (self._sim is not None and self._sim.bus_off):
            self.frames_suppressed += 1
            return False
        msg = data_frame(arbitration_id, data, extended)
        try:
            self.bus.send(msg)
        except can.CanOperationError:
            self.frames_suppressed += 1
            return False
        self.frames_sent += 1
        return True

    def send_frames(self, frames: list[tuple[int, bytes]]) -> int:
        """Send a tick's frames ``(key, data)`` (key: the id, ``| EXTENDED_KEY`` for an
        extended one) in one call, unless the device is silent (dropout, bus-off); the
        number sent. The same frames, order and counters as :meth:`send` for each."""
        if not frames:
            return 0
        if "dropout" in self._active or (self._sim is not None and self._sim.bus_off):
            self.frames_suppressed += len(frames)
            return 0
        try:
            self.bus.send_frames(frames)
        except can.CanOperationError:
            self.frames_suppressed += len(frames)
            return 0
        self.frames_sent += len(frames)
        return len(frames)

    def discard_rx(self) -> None:
        """Throw away every frame that reached the twin (a sensor that takes no commands):
        :meth:`recv_all` without building the list; on exosim the queue is just cleared."""
        if self._rxq is not None:
            if self._rxq:
                self._rxq.clear()
            return
        self.bus.clear()

    def recv_all(self, limit: int = 10000) -> list[can.Message]:
        """Every frame that reached the twin since the last call (command frames)."""
        out: list[can.Message] = []
        recv = self.bus.recv
        for _ in range(limit):
            msg = recv(0.0)
            if msg is None:
                break
            out.append(msg)
        return out

    def _set_bus_off(self, off: bool) -> None:
        if self._sim is None:
            raise ManifestError(
                f"twin of device {self.name!r}: bus_off can only be injected on the exosim "
                "transport",
                path=f"devices.{self.name}.transport.interface",
                expected="exosim",
                found=repr(self.binding.transport.interface),
            )
        self._sim.set_bus_off(off)
        self._entered_bus_off = off


def _kind_of(value: Any) -> str:
    """What a value is, for an error (a number is shown; text is not echoed)."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return repr(value)
    return type(value).__name__


def _first_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err.get("loc", ()))
    return f"{loc}: {err.get('msg')}" if loc else str(err.get("msg"))


#: Modules of this package that provide twins; missing ones are skipped.
TWIN_MODULES = (
    "exokit_sim.twin_force",
    "exokit_sim.twin_load_cell",
    "exokit_sim.twin_encoder",
    "exokit_sim.twin_imu",
    "exokit_sim.twin_emg",
    "exokit_sim.twin_valve",
    "exokit_sim.twin_cia402",
)


def twin_classes() -> dict[str, type[Twin]]:
    """Every twin this package provides, by the driver ``plugin_name`` it mirrors."""
    out: dict[str, type[Twin]] = {}
    for modname in TWIN_MODULES:
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue
            raise
        for obj in vars(mod).values():
            if (
                isinstance(obj, type)
                and issubclass(obj, Twin)
                and obj.driver
                and obj.__module__ == modname
            ):
                if obj.driver in out and out[obj.driver] is not obj:
                    raise RuntimeError(
                        f"two twins for driver {obj.driver!r}: "
                        f"{out[obj.driver].__name__} and {obj.__name__}"
                    )
                out[obj.driver] = obj
    return out
