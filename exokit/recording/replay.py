"""Open-loop replay of a recording into the same pipeline, and the ``--check`` comparison.

Every device of the replayed manifest is replaced (``build_session(device_factory=...)``)
by a :class:`ReplayDevice` that writes the recorded samples of the device's outputs at the
ticks they arrived (``/delivery`` where recorded, else the time rule: a sample arrives at the
first device tick at or after its timestamp). Commands still pass the safety stage and go
nowhere. Filters, controllers and learners run live, so ``--manifest`` can swap them; a
component named in ``feed`` and any signal the manifest reads but does not write come from
the recording too (:class:`ReplaySource`). Time comes from a :class:`ReplayClock`.

A replay is as long as the manifest's session (:meth:`Session.duration`) unless the recording
ends first (a crash, Ctrl-C, a fault, a ``--duration``-cut run, a longer ``--manifest``): then
it ends with the data, as a normal end of session, having run every tick the recording did
(an interrupted session's last tick included; ``session.duration`` cuts a trial protocol
short). ``--check`` of a session that did not complete compares the span both cover: a tail
the recording lost in a crash is no deviation. Ticks a
realtime recording skipped (``overrun: skip``, read from the recording by
:meth:`Recording.skipped_ticks`) are skipped again, so ``--check`` compares like with like.

With ``frames`` (``exokit replay --frames``) a device whose raw CAN frames were recorded keeps
its real driver, on an in-process bus (``exosim`` where installed, else python-can's
``virtual``); a :class:`FramePlayer` (in the world's
place, stepped before the devices are read) sends it the recorded received frames at the
ticks they arrived, so decoding, CRC and counter checks and staleness run again; the frames
the driver sends are kept and compared with the recorded ones by ``--check``.

``--check`` re-runs the recorded manifest and compares every output of a deterministic
component (class attribute ``deterministic``, default True) sample by sample with the
recording. Outputs a driver writes in ``write()`` (after the controllers) are written in
``read()`` by a replay device, so a component reading such an echo in the same tick sees it
one tick earlier than live.

The parts live in modules of their own: the clock (``replay_clock``), the stand-in devices
and frame player (``replay_devices``), the replay's components (``replay_components``), the
plan (``replay_plan``) and the check (``replay_check``); this module wires and runs them.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from exokit.component import Component, ComponentContext
from exokit.device import Device, TransportConfig
from exokit.manifest.model import ComponentConfig, DeviceConfig, Manifest
from exokit.recording.reader import Recording
from exokit.recording.replay_blocks import precompute_filters
from exokit.recording.replay_check import CheckRow, compare
from exokit.recording.replay_clock import ReplayClock, parse_speed
from exokit.recording.replay_components import (
    COLLECTOR_PLUGIN,
    SOURCE_PLUGIN,
    Collector,
    ReplaySource,
    _NoParams,
    _SourceParams,
    register,
)
from exokit.recording.replay_devices import EPS, Feed, FramePlayer, ReplayDevice, frame_interface
from exokit.recording.replay_plan import (
    RECORDING_SINKS,
    ReplayPlan,
    plan_replay,
    recorded_end_reason,
    recorded_manifest,
    recording_complete,
)
from exokit.registry import Registry
from exokit.session import Session, build_session
from exokit.world import WorldConfig

__all__ = [
    "COLLECTOR_PLUGIN",
    "EPS",
    "RECORDING_SINKS",
    "SOURCE_PLUGIN",
    "CheckRow",
    "Collector",
    "Feed",
    "FramePlayer",
    "ReplayClock",
    "ReplayDevice",
    "ReplayPlan",
    "ReplayResult",
    "ReplaySource",
    "build_replay",
    "compare",
    "frame_interface",
    "parse_speed",
    "plan_replay",
    "recorded_manifest",
    "register",
    "run_replay",
]


CHECK_SINK = "_check"  # the collector's name in a checked replay's manifest


@dataclass
class ReplayResult:
    summary: dict[str, Any]
    session: Session
    check: list[CheckRow] | None = None
    tolerance: float = 0.0

    @property
    def check_failed(self) -> bool:
        return self.check is not None and not all(r.ok for r in self.check)


def build_replay(
    plan: ReplayPlan,
    registry: Registry,
    *,
    check: bool = False,
    prepare: Callable[[Manifest], None] | None = None,
    blocks: bool = True,
) -> Session:
    """Wire the replay session: replay devices, replay sources, the check's collector.
    ``blocks``: filters fed only recorded samples filter them ahead, whole
    (``replay_blocks``; the same samples: False filters them tick by tick)."""
    register(registry)
    rec = plan.recording
    m = plan.manifest
    if prepare is not None:
        prepare(m)
    if check:
        m.sinks[CHECK_SINK] = ComponentConfig(plugin=COLLECTOR_PLUGIN)
    feeds: dict[str, Feed] = {}
    base = m.session.base_rate or rec.base_rate
    for name, sigs in plan.fed.items():
        c = m.components[name]
        rate = c.rate or base
        ports = {}
        for port, s in c.outputs.items():
            info = rec.signals[s]
            per = info.sample_rate / rate
            spp = round(per) if abs(per - round(per)) < 1e-6 and per >= 1 else None
            ports[port] = {
                "signal": s,
                "unit": info.unit,
                "shape": info.shape,
                "samples_per_step": None if spp == 1 else spp,
            }
        m.components[name] = c.model_copy(update={"params": {"signals": ports}})
        for s in sigs:
            t, v = rec.signal(s)
            feeds[s] = Feed(t, v)
    known = {s: f.v for s, f in feeds.items()}  # every sample the replay writes, by signal

    channels = {d: f"exokit-replay-{plan.key}-{d}" for d in plan.frame_devices}
    interface = frame_interface() if channels else "virtual"

    def factory(
        name: str, klass: type, params: BaseModel, cfg: DeviceConfig, ctx: ComponentContext
    ) -> Device:
        if name in channels:  # the real driver, on a bus the frame player feeds
            return klass(
                name,
                params,
                ctx,
                transport=TransportConfig(interface=interface, channel=channels[name]),
            )
        dev_feeds = {}
        for port, s in cfg.outputs.items():
            t, v = rec.signal(s)
            dev_feeds[port] = Feed(t, v, rec.delivery(s))
            known[s] = dev_feeds[port].v
        return ReplayDevice(
            name, params, ctx, driver=klass, feeds=dev_feeds, data_end=plan.data_end
        )

    def component_factory(
        name: str, klass: type[Component[Any]], params: BaseModel, ctx: ComponentContext
    ) -> Component[Any]:
        if klass is ReplaySource:
            assert isinstance(params, _SourceParams)
            return ReplaySource(name, params, ctx, feeds=feeds)
        return klass(name, params, ctx)

    session = build_session(
        m,
        registry,
        file=plan.file,
        lines=plan.lines,
        text=plan.text,
        duration=plan.duration,
        seed=plan.seed,
        device_factory=factory,
        component_factory=component_factory,
    )
    if blocks:
        precompute_filters(session.components, known)
    if channels:
        cfg = WorldConfig(_NoParams(), (), session.seed, session.base_rate)
        session.world = FramePlayer(
            cfg,
            {d: (channels[d], rec.frames[key].frames) for d, key in plan.frame_devices.items()},
            interface,
            session.transports,
        )
    return session


def run_replay(
    plan: ReplayPlan,
    registry: Registry,
    *,
    speed: float | None = None,
    check: bool = False,
    tolerance: float = 1e-9,
    prepare: Callable[[Manifest], None] | None = None,
    progress: Callable[[float, float], None] | None = None,
    handle_signals: bool = False,
    reference: Recording | None = None,
    blocks: bool = True,
) -> ReplayResult:
    """Build and run a replay; with ``check`` compare the outputs with the recording, or
    with ``reference`` (another recording of the same session: the one a CAN log was made
    from, when the replayed recording is that log, imported, and holds no signals)."""
    from exokit.executive import CyclicExecutive

    session = build_replay(plan, registry, check=check, prepare=prepare, blocks=blocks)
    skipped = plan.skipped
    collector = session.sinks.get(CHECK_SINK) if check else None

    def warn(msg: str) -> None:
        if len(skipped) and msg.startswith("overrun:"):
            return  # the recorded skips, replayed: reported once, in the summary
        print(f"exokit: {msg}", file=sys.stderr)

    clock = ReplayClock(session.base_rate, speed, skipped=skipped.tolist())
    ex = CyclicExecutive(
        session, clock, progress=progress, warn=warn, handle_signals=handle_signals
    )
    summary = ex.run()
    summary["replay"] = {
        "recording": plan.recording.path,
        "speed": "max" if speed is None else speed,
        "fed": plan.fed,
        "complete_recording": recording_complete(plan.recording),
        "recorded_end": recorded_end_reason(plan.recording),
        "learners": {
            n: c.plugin_name for n, c in session.components.items() if c.kind == "learner"
        },
        "planned_s": plan.planned,
        "data_end_s": plan.data_end,
        "skipped_ticks": len(skipped),
    }
    if speed is None and len(skipped):  # nothing waited: what it shows is the emulation
        lat = summary["timing"]["lateness_us"]
        summary["timing"]["lateness_us"] = {k: 0.0 for k in lat}
    if isinstance(session.world, FramePlayer):
        summary["replay"]["frames"] = {
            d: {"sent": session.world.sent[d], "received": len(session.world.tx[d])}
            for d in plan.frame_devices
        }
    result = ReplayResult(summary, session, tolerance=tolerance)
    if check:
        got = collector.result() if isinstance(collector, Collector) else {}
        result.check = compare(
            plan, session, got, tolerance, summary["sim_time_s"], reference=reference
        )
    return result
