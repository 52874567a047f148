"""CPU per sample of each CAN device class with its twin: this tree against a base tree.

Issue 18's batched frame path (twins hand exosim a tick's frames in one call, drivers take
theirs in one call and decode raw frames): every device class of the leg and the elbow,
driver and twin back to back (:class:`exokit.testing.DeviceRig`: twin step with its
sampling and packing, exosim bus, driver read with every E2E and range check, output
write, the rig's signal collection), on exosim and on python-can ``virtual`` (the
per-frame ``recv`` path a real rig takes). Each (tree, interface) runs in a fresh
subprocess, base and this tree alternating within every round, so the machine's load
hits them alike. Reported: CPU µs per device tick (``time.process_time``), median and
min..max over rounds, and the this / base ratio of the medians, with the load average.

    python -m benchmarks.bench_frame_batch --base DIR [--rounds 5] [--ticks 3000]
        [--devices torque,ft,shoe,imu,encoder,emg,valve] [--interfaces exosim,virtual]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time
from pathlib import Path

from benchmarks.tree_runs import run_in_tree

ROOT = Path(__file__).resolve().parents[1]

#: device -> (driver module, class, twin class of exokit_sim.twins_can, driver params,
#: rate Hz): the device classes of leg_sim and elbow_pam_sim (CiA 402 drives excluded:
#: canopen's own path)
DEVICES = {
    "torque": ("torque_sensor", "CanTorqueSensor", "TorqueSensorTwin", {}, 100.0),
    "ft": ("torque_sensor", "CanForceTorqueSensor", "FTSensorTwin", {}, 100.0),
    "shoe": ("load_cell", "CanShoeLoadCells", "ShoeLoadTwin", {}, 100.0),
    "imu": ("imu", "CanImu", "ImuTwin", {}, 100.0),
    "encoder": ("encoder", "CanIncrementalEncoder", "EncoderTwin", {"zero": "first"}, 250.0),
    "emg": ("emg_adc", "CanEmgAdc", "EmgAdcTwin", {"channels": [0]}, 250.0),
    "valve": ("valve", "CanValve", "ValveTwin", {}, 250.0),
}


def one(device: str, ticks: int, interface: str) -> dict:
    """CPU µs per tick of ``device`` with its twin, in this process (the tree on
    ``sys.path``)."""
    import importlib

    import numpy as np

    from exokit.device import TransportConfig
    from exokit.testing import DeviceRig
    from exokit_sim import twins_can
    from exokit_sim.twin import TwinIO

    mod, cls, twin, params, rate = DEVICES[device]
    driver = getattr(importlib.import_module(f"exokit_drivers.{mod}"), cls)
    box: list = []

    def t() -> float:
        return box[0].tb.now

    measures = {
        "torque": lambda: 20 * math.sin(3 * t()),
        "ft": lambda: np.array([20.0, 2.0, 640.0, 0.3, 15.0, -0.2]) * math.cos(2 * t()),
        "shoe": lambda: np.array([170.0, 160.0, 250.0, 60.0]) * (1 + 0.1 * math.sin(t())),
        "imu": lambda: (np.array([0.5 * math.sin(t()), 0, 1]), np.array([0, 1.0, 9.7])),
        "encoder": lambda: 1.2 * math.sin(2 * t()),
        "emg": lambda n: 1e-3 * np.sin(np.arange(n * 1.0).reshape(n, 1) + t()),
        "valve": None,
    }
    rig = DeviceRig(
        driver,
        params,
        rate=rate,
        transport=TransportConfig(interface=interface, channel=f"bench-{device}"),
        twin_cls=getattr(twins_can, twin),
        io=TwinIO(measure=measures[device]),
    )
    box.append(rig)
    if device == "valve":
        rig.command("pressure", 0.3)
    rig.run(20)
    c0 = time.process_time()
    for _ in range(ticks):
        rig.tick()
    cpu = time.process_time() - c0
    rig.close()
    import exokit_drivers

    return {"us": cpu / ticks * 1e6, "drivers": exokit_drivers.__file__}


def _spawn(tree: Path | None, device: str, ticks: int, interface: str) -> float:
    return float(run_in_tree(__file__, tree, ["--one", device, str(ticks), interface])["us"])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, help="source tree to compare against (required)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--devices", default=",".join(DEVICES))
    ap.add_argument("--interfaces", default="exosim,virtual")
    ap.add_argument("--one", nargs=3, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(one(a.one[0], int(a.one[1]), a.one[2])))
        return
    if a.base is None:
        ap.error("--base DIR is required (a source tree, e.g. from git archive)")
    devices = a.devices.split(",")
    ifaces = a.interfaces.split(",")
    trees = {"base": a.base.resolve(), "this": None}
    res: dict[tuple[str, str, str], list[float]] = {}
    load0 = os.getloadavg()[0]
    for _ in range(a.rounds):
        for dev in devices:
            for iface in ifaces:
                for name, tree in trees.items():
                    res.setdefault((dev, iface, name), []).append(_spawn(tree, dev, a.ticks, iface))
    load1 = os.getloadavg()[0]
    print(
        f"load average {load0:.1f} before, {load1:.1f} after; {a.rounds} rounds x {a.ticks} "
        "ticks; CPU µs per device tick, median (min..max)\n"
    )
    print("| device | interface | base | this | this / base |\n|---|---|---|---|---|")
    med = statistics.median
    for dev in devices:
        for iface in ifaces:
            b, t = res[(dev, iface, "base")], res[(dev, iface, "this")]
            ratios = [x / y for x, y in zip(t, b, strict=True)]
            print(
                f"| {dev} | {iface} | {med(b):.1f} ({min(b):.1f}..{max(b):.1f}) | "
                f"{med(t):.1f} ({min(t):.1f}..{max(t):.1f}) | {med(t) / med(b):.2f} "
                f"({min(ratios):.2f}..{max(ratios):.2f}) |"
            )


if __name__ == "__main__":
    main()
