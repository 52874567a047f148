"""Replay in blocks: filters fed only recorded samples filter the whole recording ahead.

A replay of the seed 000 elbow rig, with its filters fed in blocks (the default) and tick by
tick (``blocks=False``, what every replay did before), must leave every signal with the same
samples at the same times, bit for bit; a filter reading a live output keeps filtering live.
Also here: the recording reader's chunk parser against mcap's own, and the replay feed's
arrival count on timestamps that are not in order.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers_recording import recording_registry
from mcap.records import Chunk
from mcap.stream_reader import StreamReader, breakup_chunk

from exokit.cli_recording import add_recording_sinks
from exokit.executive import CyclicExecutive
from exokit.manifest import load_manifest, parse_manifest
from exokit.recording.reader import chunk_records, open_recording
from exokit.recording.replay import Feed, plan_replay, run_replay
from exokit.session import build_session

ELBOW = Path(__file__).resolve().parents[1] / "manifests" / "elbow_pam_sim.yaml"
FILTERS = {f"{m}_{k}" for m in ("biceps", "triceps") for k in ("band", "env", "norm")}


@pytest.fixture(scope="module")
def elbow(tmp_path_factory):
    """1.5 s of the elbow session, recorded."""
    path = tmp_path_factory.mktemp("blocks") / "elbow.mcap"
    m, lines, text = load_manifest(str(ELBOW))
    add_recording_sinks(m, str(path), None)
    s = build_session(
        m, recording_registry(), file=str(ELBOW), lines=lines, text=text, duration=1.5
    )
    assert CyclicExecutive(s).run()["exit"] == "completed"
    return path


def _replay(path, blocks, text=None, check=False):
    rec = open_recording(path)
    if text is None:
        plan = plan_replay(rec)
    else:
        m, lines = parse_manifest(text, "swap.yaml")
        plan = plan_replay(rec, m, file="swap.yaml", lines=lines, text=text)
    res = run_replay(plan, recording_registry(), blocks=blocks, check=check)
    assert res.summary["exit"] == "completed", res.summary["faults"]
    return res


def _samples(res):
    out = {}
    for name, sig in res.session.signals.items():
        if name.startswith("exokit.timing."):  # wall-clock measurements
            continue
        out[name] = (sig.count, sig.vbuf.copy(), sig.tbuf.copy())
    return out


def _precomputed(res):
    return {
        n for n, c in res.session.components.items() if getattr(c, "_replayed", None) is not None
    }


def _assert_same(a, b):
    assert a.keys() == b.keys()
    for name in a:
        assert a[name][0] == b[name][0], name
        np.testing.assert_array_equal(a[name][1], b[name][1], err_msg=name)  # exact
        np.testing.assert_array_equal(a[name][2], b[name][2], err_msg=name)


def test_a_replay_in_blocks_writes_every_sample_a_tick_by_tick_replay_writes(elbow):
    ticked = _replay(elbow, blocks=False)
    blocked = _replay(elbow, blocks=True, check=True)
    assert _precomputed(ticked) == set()
    assert _precomputed(blocked) == FILTERS  # the chains band -> envelope -> normalisation
    _assert_same(_samples(ticked), _samples(blocked))
    assert not blocked.check_failed  # and both equal the recorded session's outputs
    assert all(r.max_abs == 0.0 for r in blocked.check)
    assert {r.signal for r in blocked.check} >= {"biceps.activation", "triceps.activation"}


def test_a_filter_of_a_live_signal_filters_live_and_the_samples_still_match(elbow):
    text = ELBOW.read_text().replace(
        "\nsafety:",
        "\n  assist_smooth:\n    plugin: lowpass\n    rate: 250\n"
        "    inputs: {in: assist.torque}\n    outputs: {out: assist.smooth}\n"
        "    params: {cutoff: 5.0}\n\nsafety:",
        1,
    )
    ticked = _replay(elbow, blocks=False, text=text)
    blocked = _replay(elbow, blocks=True, text=text)
    assert "assist_smooth" in blocked.session.components
    assert _precomputed(blocked) == FILTERS  # assist.torque is computed live: not ahead
    assert blocked.session.signals["assist.smooth"].count > 300
    _assert_same(_samples(ticked), _samples(blocked))


def test_a_re_activated_filter_filters_live_again(elbow):
    res = _replay(elbow, blocks=True)
    band = res.session.components["biceps_band"]
    assert band.replayable() and band._process is not band.filter.process
    band.activate()  # a second activation (after a fault): reset, and live from then on
    assert band._process == band.filter.process


def test_an_mvc_normalisation_calibrated_by_an_event_is_not_replayed_ahead(elbow):
    res = _replay(elbow, blocks=True)
    norm = res.session.components["biceps_norm"]
    assert norm.replayable()
    norm.params = norm.params.model_copy(update={"calibrate_on": "biceps"})
    assert not norm.replayable()


def test_chunk_records_are_mcaps_own(elbow):
    with open(elbow, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(chunks) > 3
    for c in chunks:
        mine = chunk_records(c)
        assert mine == breakup_chunk(c, validate_crc=True)
        assert len(mine) > 0
    c = chunks[0]
    cut = Chunk(
        message_start_time=c.message_start_time,
        message_end_time=c.message_end_time,
        uncompressed_size=c.uncompressed_size - 5,
        uncompressed_crc=0,
        compression="",
        data=breakup_raw(c)[:-5],
    )
    with pytest.raises(ValueError, match=r"past the chunk's end|incomplete"):
        chunk_records(cut)


def breakup_raw(c: Chunk) -> bytes:
    """The uncompressed records of chunk ``c``."""
    from mcap.stream_reader import get_chunk_data_stream

    stream, size = get_chunk_data_stream(c)
    return stream.read(size)


def test_a_feed_counts_arrivals_the_same_on_timestamps_out_of_order():
    t = np.array([0.0, 0.004, 0.012, 0.008, 0.016])  # one sample stamped late
    f = Feed(t, np.arange(5.0))
    assert [f.upto(now) for now in (0.0, 0.004, 0.008, 0.012)] == [1, 2, 2, 4]
    g = Feed(np.sort(t), np.arange(5.0))
    assert [g.upto(now) for now in (0.0, 0.004, 0.008, 0.012, 1.0)] == [1, 2, 3, 4, 5]


def test_block_times_reads_the_timestamps_since_the_last_read_across_the_ring_wrap():
    from exokit.signals import Input, Signal, SignalSpec, Timebase

    sig = Signal(SignalSpec("x", "1", (), 250.0, "w"), Timebase(), capacity=8)
    a, b = Input(sig), Input(sig)
    for k in range(3):  # 3 blocks of 3: the third wraps the 8-sample ring
        t = np.arange(3 * k, 3 * k + 3) / 250.0
        sig.write_block(np.arange(3.0), t)
        np.testing.assert_array_equal(a.block_times(), t)
        times, _ = b.block_with_times()
        np.testing.assert_array_equal(times, t)
    assert len(a.block_times()) == 0
