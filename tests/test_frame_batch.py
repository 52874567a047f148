"""The batched frame path of issue 18 and the compiled DBC codecs.

* Compiled codecs (``exokit_models.dbc_compiled``): ``TxFrame.pack`` and
  ``RxFrame.accept_data`` give the bytes, values, faults and state of the generic code
  (``TxFrame.pack`` called on the class, ``RxFrame.check``) on every message of every DBC
  exokit ships or the tests use, for valid, corrupted, repeated and out-of-range frames.
* The exosim batch: a twin's tick of frames in one ``send_frames``, a driver's in one
  ``take``; every converted device class gives the same samples through the batch, through
  exosim frame by frame (``recv``) and on python-can ``virtual`` (the real rig's path);
  frames keep their order and time stamps inside a batch (a raw python-can bus on the
  channel sees them as before); a corrupted or a dropped frame inside a batch faults its
  own device and no other on the bus.
"""

from __future__ import annotations

import math
from typing import Any

import can
import numpy as np
import pytest
from conftest import SHARED
from helpers_can import close_sim_buses, unique_channel
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_twins_can import CASES as TWIN_CASES
from test_twins_can import make

from exokit.device import TransportConfig
from exokit.errors import DeviceFault
from exokit.testing import DeviceRig
from exokit.transport import Transports
from exokit_drivers.can_transport import EXTENDED_KEY, open_can_endpoint
from exokit_drivers.emg_adc import CanEmgAdc
from exokit_drivers.imu import CanImu
from exokit_drivers.load_cell import CanShoeLoadCells
from exokit_drivers.torque_sensor import CanTorqueSensor
from exokit_drivers.valve import CanValve
from exokit_models.dbc import builtin_dbc_names, load_dbc, raw_limits
from exokit_models.dbc_frames import FrameCodec, RxFrame, TxFrame
from exokit_models.dbc_params import DbcParams
from exokit_sim import simbus
from exokit_sim import twins_can as T
from exokit_sim.twin import TwinIO

DBC_DIR = SHARED / "data" / "can" / "dbc"
DBCS = [*builtin_dbc_names(), str(DBC_DIR / "cantools_open_actuator.dbc")]
MM5 = (str(DBC_DIR / "cantools_abs_bosch_mm5_10.dbc"), "cp1252")


@pytest.fixture(autouse=True)
def _isolated():
    close_sim_buses()
    yield
    close_sim_buses()


def _messages() -> list[tuple[str, Any]]:
    out = []
    for spec in [*((d, None) for d in DBCS), MM5]:
        db = load_dbc(spec[0], spec[1])
        out += [(f"{spec[0].rsplit('/', 1)[-1]}:{m.name}", m) for m in db.messages]
    return out


MESSAGES = _messages()
#: the messages with an integer layout (the others have no compiled accept: ``check`` only)
FAST = [(n, m) for n, m in MESSAGES if FrameCodec(m).fast]


# -- compiled codecs -------------------------------------------------------------------------
def _tx_pair(msg, crc: str) -> tuple[TxFrame, TxFrame]:
    kw = {"crc": crc} if any(s.name == "CRC8" for s in msg.signals) else {"crc": "none"}
    return TxFrame(msg, **kw), TxFrame(msg, **kw)


def _outcome(fn, *args) -> Any:
    try:
        return ("ok", fn(*args))
    except Exception as exc:  # the same exception type and text on both paths
        return ("raised", type(exc).__name__, str(exc))


@pytest.mark.parametrize("name,msg", MESSAGES, ids=[n for n, _ in MESSAGES])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_compiled_pack_gives_the_generic_bytes(name, msg, data):
    compiled, generic = _tx_pair(msg, "j1850")
    assert ("pack" in vars(compiled)) == compiled.codec.fast  # compiled where it can be
    for _ in range(4):
        raw = {}
        for sig in msg.signals:
            if data.draw(st.booleans()):
                lo, hi = raw_limits(sig)
                v = data.draw(st.integers(lo - 2, hi + 2) | st.floats(lo - 1.0, hi + 1.0))
                raw[sig.name] = v
        counter = data.draw(st.none() | st.integers(-1, 20))
        a = _outcome(compiled.pack, raw, counter)
        b = _outcome(TxFrame.pack, generic, raw, counter)
        assert a == b
        assert compiled.counter == generic.counter


@pytest.mark.parametrize("name,msg", FAST, ids=[n for n, _ in FAST])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(payload=st.binary(min_size=8, max_size=9))
def test_compiled_decode_gives_cantools_raw_values(name, msg, payload):
    codec = FrameCodec(msg)
    assert codec.fast_decode is not None
    want = msg.decode(payload[: msg.length], decode_choices=False, scaling=False)
    assert codec.decode(payload) == want


def _owner(**params: Any):
    p = DbcParams(dbc="exokit_torque", **params)

    class Owner:  # the FrameOwner protocol: parameters and the fault naming the device
        def __init__(self) -> None:
            self.params = p

        def fault(self, what: str) -> DeviceFault:
            return DeviceFault("dev", what)

    return Owner()


def _rx_state(rx: RxFrame) -> tuple:
    return (
        rx.last_counter,
        rx.last_seq,
        rx.last_values,
        rx.last_raw,
        rx.same_count,
        rx.last_time,
        rx.frames,
    )


#: The messages a driver reads data from (a frame of only CRC and counter has nothing to accept).
WITH_DATA = [(n, m) for n, m in FAST if any(s.name not in ("CRC8", "Counter") for s in m.signals)]


@pytest.mark.parametrize("name,msg", WITH_DATA, ids=[n for n, _ in WITH_DATA])
@pytest.mark.parametrize("stuck", [None, 3])
def test_compiled_accept_gives_the_generic_values_and_faults(name, msg, stuck):
    """A stream of good, corrupted, repeated, skipped, short and out-of-range frames: the
    compiled ``accept_data`` and the generic ``check`` return and raise the same, and
    leave the same state, frame after frame (each fault resets both, as a driver's
    re-activation does)."""
    has_crc = any(s.name == "CRC8" for s in msg.signals)
    crc = "j1850" if has_crc else "none"
    owner = _owner(crc=crc, max_lost_frames=1, stuck_frames=stuck)
    data_sigs = [s.name for s in msg.signals if s.name not in ("CRC8", "Counter")]
    status = [s for s in data_sigs if s in ("Overload", "CellFault", "Fault")]
    data_sigs = [s for s in data_sigs if s not in status]
    steps = {data_sigs[0]: 0.25 * (msg.signals[0].maximum or 1.0) + 1.0}
    fast = RxFrame(owner, msg, data_sigs, status, max_step=steps)
    ref = RxFrame(owner, msg, data_sigs, status, max_step=steps)
    assert "accept_data" in vars(fast)  # compiled
    tx = TxFrame(msg, crc=crc)
    rng = np.random.default_rng(7)
    seen = {"ok": 0, "raised": 0}
    for k in range(400):
        raw = {}
        for sig in msg.signals:
            lo, hi = raw_limits(sig)
            if k % 7 == 0 or sig.name in status:
                raw[sig.name] = int(rng.integers(lo, hi + 1)) if rng.random() < 0.1 else 0
            else:  # near the middle of the DBC's range
                mid = (lo + hi) // 2
                if sig.minimum is not None and sig.maximum is not None:
                    mid = tx.raw(sig.name, 0.5 * (sig.minimum + sig.maximum))
                raw[sig.name] = int(np.clip(mid + rng.integers(-3, 4), lo, hi))
        seq = "SampleCounter" if any(s.name == "SampleCounter" for s in msg.signals) else None
        if seq and rng.random() < 0.9:
            raw[seq] = k % (1 << msg.get_signal_by_name(seq).length)
        data = bytearray(tx.pack(raw))
        r = rng.random()
        if r < 0.05:
            data[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))  # bit flip
        elif r < 0.08:
            data = data[:-1]  # short frame
        elif r < 0.10:
            data = data + b"\x00"  # longer than the DBC
        elif r < 0.13:
            tx.counter = (tx.counter + 2) % max(tx.counter_mod, 1)  # frames lost
        elif r < 0.15 and tx.counter_mod:
            tx.counter = (tx.counter - 1) % tx.counter_mod  # repeated counter
        payload = bytes(data) if k % 2 else data
        now = 0.01 * k
        a = _outcome(fast.accept_data, payload, now)
        b = _outcome(ref.check, payload, now)
        assert a == b, k
        assert _rx_state(fast) == _rx_state(ref), k
        seen[a[0]] += 1
        if a[0] == "raised" and rng.random() < 0.5:
            fast.reset()
            ref.reset()
    assert seen["ok"] > 100 and seen["raised"] > 10, seen  # both paths exercised


# -- the batch against frame by frame ----------------------------------------------------------
def _make(driver, twin, params, measure, interface, rate, batch: bool, actuate=None):
    """test_twins_can's rig, its driver reading as one batch on exosim or frame by frame."""
    rig = make(
        driver,
        twin,
        params,
        measure=measure,
        actuate=actuate,
        interface=interface,
        rate=rate,
        seed=5,
    )
    rig.dev.batch_reads = batch
    return rig


#: test_twins_can's driver/twin cases (torque, F/T, both encoders, IMU) and the classes
#: it compares elsewhere or not at all
CLASSES = {
    **TWIN_CASES,
    "shoe": (
        CanShoeLoadCells,
        T.ShoeLoadTwin,
        {"tare_frames": 3},
        lambda t: np.array([170.0, 160.0, 250.0, 60.0]) * (1 + 0.2 * math.sin(5 * t)),
        100,
    ),
    "emg": (
        CanEmgAdc,
        T.EmgAdcTwin,
        {"channels": [0, 1, 2]},
        lambda t, n: 1e-3 * np.sin(np.arange(3.0 * n).reshape(n, 3) + 40 * t),
        250,
    ),
    "emg_one_channel": (
        CanEmgAdc,
        T.EmgAdcTwin,
        {"channels": [0]},
        lambda t, n: 1e-3 * np.sin(np.arange(1.0 * n).reshape(n, 1) + 40 * t),
        250,
    ),
    "valve": (CanValve, T.ValveTwin, {}, None, 250),
}


@pytest.mark.parametrize("case", sorted(CLASSES))
def test_batch_per_frame_and_virtual_give_the_same_samples(case):
    driver, twin, params, fn, rate = CLASSES[case]
    out = {}
    for variant in ("batch", "exosim-frames", "virtual"):
        iface = "virtual" if variant == "virtual" else "exosim"
        pushed: list[float] = []
        rig = _make(driver, twin, params, fn, iface, rate, variant == "batch", pushed.append)
        if case == "valve":
            rig.command("pressure", 0.25)
        rig.run(0.6)
        out[variant] = (
            {p: rig.values(p) for p in rig.signals},
            rig.dev.frames_received,
            rig.twin.frames_sent,
            pushed,
        )
        rig.close()
    ref = out["batch"]
    assert ref[1] > 0.5 * rate and ref[2] >= ref[1]
    for variant in ("exosim-frames", "virtual"):
        sig, received, sent, pushed = out[variant]
        assert (received, sent) == (ref[1], ref[2]), variant
        np.testing.assert_array_equal(np.asarray(pushed), np.asarray(ref[3]))
        for port, (t, v) in ref[0].items():
            assert len(t) > 0, port
            np.testing.assert_array_equal(sig[port][0], t, err_msg=f"{variant} {port} times")
            np.testing.assert_array_equal(sig[port][1], v, err_msg=f"{variant} {port}")


def test_a_batch_keeps_order_and_time_stamps_and_a_raw_bus_sees_the_frames():
    """An IMU sends three frames per sample; two samples fall due in one step: the
    driver's endpoint takes six raw frames in the order sent, stamped with the channel's
    time, ``recv`` turns them into the messages exosim always delivered, and a raw
    python-can bus on the channel receives the same frames as messages."""
    channel = unique_channel("order")
    transport = TransportConfig(interface="exosim", channel=channel)
    rig = DeviceRig(
        CanImu,
        {},
        rate=100.0,
        transport=transport,
        twin_cls=T.ImuTwin,
        io=TwinIO(measure=lambda: (np.zeros(3), np.array([0.0, 0.0, 9.81]))),
    )
    raw_bus = can.Bus(interface="exosim", channel=channel)
    twin, ep = rig.twin, rig.dev.bus
    twin.step(0.0, 0.0)  # the first sample
    ep.take(100)
    while raw_bus.recv(0.0) is not None:
        pass
    twin.step(0.02, 0.02)  # two samples due at once
    taken = ep.take(100)
    ids = [tx.frame_id for tx in twin.order]
    assert [key for key, _, _ in taken] == ids * 2
    assert [t for _, _, t in taken] == [0.02] * 6
    seen = [raw_bus.recv(0.0) for _ in range(6)]
    assert raw_bus.recv(0.0) is None
    assert [(m.arbitration_id, bytes(m.data), m.timestamp) for m in seen] == [
        (k, bytes(d), t) for k, d, t in taken
    ]
    # the sample counter is the same within a sample and advances between the two
    seqs = [d[1] >> 4 for _, d, _ in taken]
    assert seqs[:3] == [seqs[0]] * 3 and seqs[3:] == [(seqs[0] + 1) % 16] * 3
    # recv on the endpoint: the message exosim delivers for a raw frame
    twin.step(0.01, 0.03)
    msgs = [ep.recv(0.0) for _ in range(3)]
    assert ep.recv(0.0) is None
    for m, fid in zip(msgs, ids, strict=True):
        assert (m.arbitration_id, m.timestamp, m.channel, m.is_rx) == (fid, 0.03, channel, True)
        assert not (m.is_extended_id or m.is_error_frame or m.is_remote_frame)
        assert isinstance(m.data, bytearray) and m.dlc == len(m.data) == 8
    raw_bus.shutdown()
    rig.close()


class _TwoDevices:
    """A torque sensor and a sensing shoe on one exosim bus, and the devices' side of
    that bus sending their frames as one batch per tick."""

    def __init__(self) -> None:
        self.transports = Transports.for_session()
        cfg = TransportConfig(interface="exosim", channel="two")
        self.torque = DeviceRig(
            CanTorqueSensor, {}, rate=100.0, transport=cfg, transports=self.transports
        )
        self.shoe = DeviceRig(
            CanShoeLoadCells,
            {"tare_frames": 0},
            rate=100.0,
            transport=cfg,
            transports=self.transports,
            name="shoe",
        )
        self.ep = open_can_endpoint(self.transports, "devices", cfg, side="device")
        self.tx_torque = TxFrame(load_dbc("exokit_torque").get_message_by_name("TorqueSensor"))
        self.tx_shoe = TxFrame(load_dbc("exokit_loadcell").get_message_by_name("ShoeLoad"))
        self.k = 0

    def frames(self) -> tuple[tuple[int, bytes], tuple[int, bytes]]:
        seq = {"SampleCounter": self.k % 16}
        torque = self.tx_torque.pack({"Torque": 1000 + self.k, **seq})
        shoe = self.tx_shoe.pack({"HeelLateral": 400 + self.k, "Toe": 300, **seq})
        return (self.tx_torque.key, torque), (self.tx_shoe.key, shoe)

    def tick(self, batch: list[tuple[int, bytes]]) -> dict[str, Any]:
        now = self.torque.tick_time()
        self.ep.sim_channel.now = now
        self.ep.send_frames(batch)
        self.k += 1
        out = {}
        for name, rig in (("torque", self.torque), ("shoe", self.shoe)):
            try:
                rig.tick()
                out[name] = "ok"
            except DeviceFault as exc:
                rig.k += 1
                out[name] = exc.reason
        return out


def test_a_corrupted_frame_inside_a_batch_faults_its_device_only():
    two = _TwoDevices()
    for _ in range(5):
        assert two.tick(list(two.frames())) == {"torque": "ok", "shoe": "ok"}
    torque, shoe = two.frames()
    bad = bytearray(shoe[1])
    bad[3] ^= 0x10  # one bit of a cell's value
    out = two.tick([torque, (shoe[0], bytes(bad))])
    assert out["torque"] == "ok"
    assert "CRC8 mismatch" in out["shoe"] and "ShoeLoad" in out["shoe"]
    assert two.torque.dev.outputs["torque"].signal.count == 6


def test_a_frame_dropped_from_a_batch_faults_its_device_only():
    two = _TwoDevices()
    for _ in range(3):
        two.tick(list(two.frames()))
    torque, _ = two.frames()
    assert two.tick([torque]) == {"torque": "ok", "shoe": "ok"}  # within stale_after
    torque, _ = two.frames()
    out = two.tick([torque])
    assert out["torque"] == "ok"
    assert "stale" in out["shoe"] and "ShoeLoad" in out["shoe"]
    # the shoe's next frame after the gap skips two counter values: lost frames
    torque, shoe = two.frames()
    out = two.tick([torque, shoe])
    assert out["torque"] == "ok" and "lost" in out["shoe"]


def test_send_frames_on_a_bus_off_channel_sends_nothing():
    channel = unique_channel("off")
    rig = DeviceRig(
        CanTorqueSensor,
        {},
        transport=TransportConfig(interface="exosim", channel=channel),
        twin_cls=T.TorqueSensorTwin,
        io=TwinIO(measure=lambda: 1.0),
    )
    rig.run(3)
    sent = rig.twin.frames_sent
    simbus.channel(channel).set_bus_off(True)
    rig.twin.step(0.01, rig.tick_time())
    assert rig.twin.frames_sent == sent and rig.twin.frames_suppressed == 1
    with pytest.raises(can.CanOperationError, match="bus-off"):
        rig.twin.bus.send_frames([(rig.twin.tx.key, bytes(8))])
    simbus.channel(channel).set_bus_off(False)
    assert rig.dev.bus.take(10) == []
    rig.close()


def test_extended_ids_keep_their_flag_through_the_batch():
    ch = unique_channel("ext")
    transports = Transports.for_session()
    cfg = TransportConfig(interface="exosim", channel=ch)
    host = open_can_endpoint(transports, "host", cfg)
    host.claim([(0x123, True), (0x123, False)])
    dev = open_can_endpoint(transports, "dev", cfg, side="device")
    dev.send_frames([(0x123 | EXTENDED_KEY, b"\x01"), (0x123, b"\x02")])
    a, b = host.recv(0.0), host.recv(0.0)
    assert (a.arbitration_id, a.is_extended_id, bytes(a.data)) == (0x123, True, b"\x01")
    assert (b.arbitration_id, b.is_extended_id, bytes(b.data)) == (0x123, False, b"\x02")
    host.shutdown()
    dev.shutdown()
