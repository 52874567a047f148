"""How a session ends when it does not complete: a fault, a part that raises, SIGINT/SIGTERM,
a hung part the stop watchdog abandons; and the shutdown every session ends with.

The safe state comes first (every actuator to its safe value), then the report (``fault``,
``safe_state`` and ``session_end`` events, the summary's ``faults``). :class:`SessionEnding`
holds these steps of :class:`exokit.executive.CyclicExecutive`.
"""

from __future__ import annotations

import contextlib
import gc
import signal as _signal
import sys
import threading
import time
from collections.abc import Callable, Generator
from typing import TYPE_CHECKING, Any, cast

from exokit.component import Component
from exokit.errors import ManifestError, SessionFault
from exokit.events import FAULT, SAFE_STATE, SESSION_END, Event
from exokit.registry import CONTAINED
from exokit.session import Session
from exokit.watchdog import GRACE_S, StopWatchdog

if TYPE_CHECKING:
    from exokit.device import Device
    from exokit.run_summary import SignalStats


class PartFailure(SessionFault):
    """A part's lifecycle method raised something exokit did not define (a plugin's bug,
    ``sys.exit``): a fault named after the part, never bad input."""


@contextlib.contextmanager
def blamed_on(part: Component, method: str) -> Generator[None, None, None]:
    """A lifecycle method that raises (``SystemExit`` too) is a fault named after its part;
    bad parameters (``ManifestError``) stay bad input."""
    try:
        yield
    except (ManifestError, SessionFault):
        raise
    except CONTAINED as exc:
        raise PartFailure(
            part.name, f"{method} failed ({part.plugin_name}): {describe(exc)}"
        ) from exc


def describe(exc: BaseException) -> str:
    if isinstance(exc, SystemExit):
        return f"called sys.exit({exc.code!r})"
    return f"{type(exc).__name__}: {exc}"


class SessionEnding:
    """The ending steps of the executive (see the module docstring)."""

    s: Session
    exit: str
    stop_reason: str | None
    faults: list[dict[str, Any]]
    summary: dict[str, Any] | None
    _watchdog: StopWatchdog | None
    _wall0: float
    _listeners: list[Callable[[Event], None]]
    _sig_stats: list[SignalStats]

    if TYPE_CHECKING:  # the executive's own

        def _all_parts(self) -> list[Component]: ...

        def emit(self, kind: str, source: str = "exokit", **data: Any) -> None: ...

        def _summary(self, wall: float) -> dict[str, Any]: ...

    def _failing_component(self, exc: BaseException) -> str:
        """Name of the component whose method raised (walks the traceback; zero hot-path cost)."""
        if isinstance(exc, SessionFault):
            return exc.source
        parts = {id(p): p.name for p in self._all_parts()}
        name = "exokit"
        tb = exc.__traceback__
        while tb is not None:
            obj = tb.tb_frame.f_locals.get("self")
            if obj is not None and id(obj) in parts:
                name = parts[id(obj)]
            tb = tb.tb_next
        return name

    def _claim_ending(self) -> None:
        """The loop ends the session itself; if the stop watchdog took over already, this
        thread waits for it to exit the process (it must not touch the devices again)."""
        if self._watchdog is not None and not self._watchdog.claim():
            threading.Event().wait()

    def _watchdog_latch(self, reason: str) -> None:
        """The stop watchdog's latch (from its thread): every actuator to its safe value."""
        s = self.s
        errors = s.safety.latch(s.devices, reason)
        for e in errors:
            self.faults.append(
                {"time_s": round(s.timebase.now, 6), "source": "safety", "reason": e}
            )

    def _busy_part(self) -> str:
        """The part whose method the main thread is in (the hung one), or "exokit"."""
        parts = {id(p): p.name for p in self._all_parts()}
        frame = sys._current_frames().get(threading.main_thread().ident or -1)
        while frame is not None:  # innermost first
            obj = frame.f_locals.get("self")
            if obj is not None and id(obj) in parts:
                return parts[id(obj)]
            frame = frame.f_back
        return "exokit"

    def _abandon(self, signum: int) -> dict[str, Any]:
        """The stop watchdog's ending (from its thread, bounded by it): the fault, the
        events, the sinks' last data, the summary and the session-end hooks (recordings
        get their /summary). Devices and components are left alone: one of them is hung."""
        s = self.s
        name = _signal.Signals(signum).name
        self.exit = "interrupted"
        self.stop_reason = name
        hung = self._busy_part()
        reason = (
            f"interrupted by {name}; {hung} did not return within {GRACE_S:g} s, the "
            "watchdog latched the safe state"
        )
        now = round(s.timebase.now, 6)
        self.faults.insert(0, {"time_s": now, "source": "operator", "reason": reason})
        self.emit(FAULT, source="operator", reason=reason)
        self.emit(SAFE_STATE, reason=reason)
        self.emit(SESSION_END, reason=self.exit)
        for ev in s.events.drain():
            for sink in s.sinks.values():
                with contextlib.suppress(Exception):
                    sink.on_event(ev)
        for sink in s.sinks.values():
            with contextlib.suppress(Exception):
                sink.deactivate()
        self.summary = self._summary(time.perf_counter() - self._wall0)
        return self.summary

    def _on_failure(self, exc: BaseException) -> None:
        s = self.s
        self._claim_ending()
        if isinstance(exc, KeyboardInterrupt):
            self.exit = "interrupted"
            if self.stop_reason is None:  # raised, not handled: Ctrl-C, or the CLI's SIGTERM
                self.stop_reason = _signal.Signals(getattr(exc, "signum", _signal.SIGINT)).name
            source, reason = "operator", f"interrupted by {self.stop_reason}"
        elif isinstance(exc, GeneratorExit):  # steps() closed by its caller
            self.exit = "stopped"
            source, reason = "caller", "stopped by the caller before the session's end"
        else:
            self.exit = "fault"
            s.failure = exc
            source = self._failing_component(exc)
            reason = exc.reason if isinstance(exc, SessionFault) else describe(exc)
        # Safe state first, then report.
        errors = s.safety.latch(s.devices, reason)
        now = s.timebase.now
        self.faults.append({"time_s": round(now, 6), "source": source, "reason": reason})
        for e in errors:
            self.faults.append({"time_s": round(now, 6), "source": "safety", "reason": e})
        self.emit(FAULT, source=source, reason=reason)
        self.emit(SAFE_STATE, reason=reason)
        self.emit(SESSION_END, reason=self.exit)
        for _ in range(8):  # as at a normal end: events emitted while delivering count too
            if not s.events:
                break
            for ev in s.events.drain():
                for fn in self._listeners:
                    try:
                        fn(ev)
                    except Exception as e2:  # shutting down after a fault: keep going
                        self.faults.append(
                            {
                                "time_s": round(now, 6),
                                "source": "exokit",
                                "reason": f"on_event after fault: {e2}",
                            }
                        )

    def _shutdown(self, started: bool) -> None:
        s = self.s
        gc.unfreeze()
        for p in reversed(self._all_parts()):
            was = getattr(p, "active", False)
            try:
                if p.kind == "device":
                    p.active = False
                    if not was and started:
                        continue
                p.deactivate()
            except CONTAINED as exc:
                self._shutdown_fault(p, was, f"deactivate failed: {describe(exc)}")
        if s.world is not None:
            try:
                s.world.close()
            except CONTAINED as exc:
                self._shutdown_fault(None, False, f"close failed: {describe(exc)}")
        for st in getattr(self, "_sig_stats", []):
            with contextlib.suppress(SessionFault):
                st.drain()

    def _shutdown_fault(self, part: Component | None, was_active: bool, reason: str) -> None:
        """A part that failed to shut down: a device that may not have made itself safe is
        latched (with every device not yet deactivated), and the session is no longer
        ``completed``."""
        s = self.s
        now = round(s.timebase.now, 6)
        errors: list[str] = []
        if part is not None and part.kind == "device" and was_active:
            dev = cast("Device", part)
            dev.active = True
            try:
                errors = s.safety.latch(s.devices, f"{part.name}: {reason}")
            finally:
                dev.active = False
        self.faults.append(
            {"time_s": now, "source": part.name if part else "world", "reason": reason}
        )
        self.faults.extend({"time_s": now, "source": "safety", "reason": e} for e in errors)
        if self.exit == "completed":
            self.exit = "fault"
