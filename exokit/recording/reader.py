"""Reading exokit recordings, also the ones a crash left without a footer.

The file is scanned record by record, in order, with every length checked against the file
size before it is read (the way MCAP's ``NonSeekingReader`` walks a stream, but able to say
where a file breaks). Every complete chunk is recovered; a record cut off at the end (a
``kill -9`` in the middle of a write) or a missing footer is noted in ``Recording.problems``
and is not an error. Anything else (an empty file, not MCAP, not exokit, a newer format, a
chunk whose CRC does not match) is a :class:`RecordingError` naming the file and the byte.
``exokit repair`` rewrites a recovered file with a proper footer.
"""

from __future__ import annotations

import io
import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import get_chunk_data_stream

from exokit.errors import RecordingError
from exokit.recording import format as fmt

MAGIC = b"\x89MCAP0\r\n"
_HINT = "run `exokit repair {file}` to rewrite what can be recovered"


@dataclass(frozen=True)
class SignalInfo:
    """A recorded signal: what its channel metadata says."""

    name: str
    unit: str
    shape: tuple[int, ...]
    sample_rate: float
    writer: str
    writer_kind: str
    writer_plugin: str


@dataclass
class RawRecords:
    """What a scan found, in file order (used by the reader and by repair)."""

    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    order: list[Any] = field(default_factory=list)  # schemas, channels, messages, metadata
    data_end: bool = False
    footer: bool = False
    size: int = 0
    good_until: int = 0  # offset after the last record read completely
    problems: list[str] = field(default_factory=list)
    skipped_chunks: list[int] = field(default_factory=list)


def _opname(op: int) -> str:
    try:
        return Opcode(op).name.lower()
    except ValueError:
        return f"unknown (opcode 0x{op:02x})"


def scan(path: str | Path, *, skip_corrupt: bool = False) -> RawRecords:
    """Read every complete record of ``path`` (see the module docstring).

    ``skip_corrupt``: a chunk whose CRC or compression is broken is skipped and noted
    instead of raising (repair); a record that cannot be framed ends the scan either way.
    """
    p = Path(path)
    name = str(p)
    hint = _HINT.format(file=name)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise RecordingError("no such recording", file=name) from None
    except IsADirectoryError:
        raise RecordingError("is a directory, not a recording", file=name) from None
    out = RawRecords(size=len(data))
    if not data:
        raise RecordingError(
            "the file is empty (0 bytes): the recording never started",
            file=name,
            expected="an MCAP file",
        )
    if len(data) < 8 and data == MAGIC[: len(data)]:
        raise RecordingError(
            f"truncated at byte {len(data)}, inside the MCAP magic",
            file=name,
            expected="an MCAP file",
        )
    if data[:8] != MAGIC:
        raise RecordingError(
            "not an MCAP file",
            file=name,
            offset=0,  # the file's bytes
            expected=f"the MCAP magic {MAGIC!r}",  # are never quoted
            found="other bytes",
        )
    view = memoryview(data)
    pos = 8
    n = len(data)
    while pos < n:
        if out.footer:
            if data[pos:] != MAGIC:
                out.problems.append(
                    f"{n - pos} unexpected bytes after the footer (from byte {pos})"
                )
            break
        if pos + 9 > n:
            out.problems.append(
                f"truncated at byte {n}: a record header at byte {pos} is incomplete"
            )
            break
        op = data[pos]
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        end = pos + 9 + length
        if op == 0 or op > 0x0F:
            msg = (
                f"corrupt data: a record of unknown type ({_opname(op)}) where a record "
                "should start; the rest of the file cannot be framed"
            )
            if not skip_corrupt:
                raise RecordingError(msg, file=name, offset=pos, hint=hint)
            out.problems.append(f"at byte {pos}: {msg}")
            break
        if end > n:
            out.problems.append(
                f"truncated at byte {n}: the {_opname(op)} record at byte {pos} needs "
                f"{length} bytes, {n - pos - 9} are there"
            )
            break
        body = ReadDataStream(io.BytesIO(view[pos + 9 : end]))
        try:
            rec = _read(op, body, length)
        except Exception as exc:
            msg = f"corrupt {_opname(op)} record ({type(exc).__name__}: {exc})"
            if not skip_corrupt:
                raise RecordingError(msg, file=name, offset=pos, hint=hint) from None
            out.problems.append(f"at byte {pos}: {msg}")
            break
        if isinstance(rec, Chunk):
            try:
                inner = chunk_records(rec)
            except Exception as exc:
                msg = f"corrupt chunk ({type(exc).__name__}: {exc})"
                if not skip_corrupt:
                    raise RecordingError(msg, file=name, offset=pos, hint=hint) from None
                out.problems.append(f"at byte {pos}: {msg}; skipped")
                out.skipped_chunks.append(pos)
                inner = []
            for r in inner:
                _add(out, r, name, pos)
        elif isinstance(rec, Header):
            out.header = rec
        elif isinstance(rec, DataEnd):
            out.data_end = True
        elif isinstance(rec, Footer):
            out.footer = True
        elif not out.data_end and rec is not None:
            _add(out, rec, name, pos)  # after DataEnd: the summary section repeats what we have
        pos = end
        out.good_until = pos
    if out.header is None:
        raise RecordingError(
            "truncated before its header",
            file=name,
            offset=8,
            expected="an MCAP header record",
            hint=hint,
        )
    if not out.footer and not any(pr.startswith("truncated") for pr in out.problems):
        out.problems.append("no footer: the session did not end cleanly")
    return out


#: a chunk's record header (opcode u8, length u64) and a message's fixed fields (channel
#: u16, sequence u32, log_time u64, publish_time u64), as the MCAP spec lays them out
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")


def chunk_records(chunk: Chunk) -> list[Any]:
    """The schema, channel and message records of ``chunk``, decompressed and its CRC
    checked: what ``mcap.stream_reader.breakup_chunk(chunk, validate_crc=True)`` returns,
    with each message's fields unpacked by one ``struct`` call instead of mcap's five
    stream reads (most of a recording's read time is its messages; tests compare the two).
    Raises ValueError on a record that runs past the chunk's end."""
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    data = stream.read(size)
    out: list[Any] = []
    pos = 0
    head, msg = _RECORD_HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
    message = int(Opcode.MESSAGE)
    while pos < size:
        if pos + 9 > size:
            raise ValueError(f"a record header at byte {pos} of the chunk is incomplete")
        op, length = head(data, pos)
        start = pos + 9
        end = start + length
        if end > size:
            raise ValueError(f"a record at byte {pos} runs past the chunk's end")
        if op == message:
            if length < 22:
                raise ValueError(f"a message record at byte {pos} is {length} bytes long")
            cid, seq, log_time, publish_time = msg(data, start)
            out.append(Message(cid, log_time, data[start + 22 : end], publish_time, seq))
        elif op in (Opcode.CHANNEL, Opcode.SCHEMA):
            out.append(_read(op, ReadDataStream(io.BytesIO(data[start:end])), length))
        pos = end
    return out


def _read(op: int, s: ReadDataStream, length: int) -> Any:
    if op == Opcode.HEADER:
        return Header.read(s)
    if op == Opcode.SCHEMA:
        return Schema.read(s)
    if op == Opcode.CHANNEL:
        return Channel.read(s)
    if op == Opcode.MESSAGE:
        return Message.read(s, length)
    if op == Opcode.CHUNK:
        return Chunk.read(s)
    if op == Opcode.METADATA:
        return Metadata.read(s)
    if op == Opcode.ATTACHMENT:
        return Attachment.read(s)
    if op == Opcode.DATA_END:
        return DataEnd.read(s)
    if op == Opcode.FOOTER:
        return Footer.read(s)
    return None  # indexes and statistics: not needed to read the data


def _add(out: RawRecords, r: Any, name: str, pos: int) -> None:
    if isinstance(r, Schema):
        out.schemas[r.id] = r
    elif isinstance(r, Channel):
        out.channels[r.id] = r
    elif isinstance(r, Message):
        if r.channel_id not in out.channels:
            raise RecordingError(
                f"a message of channel {r.channel_id}, which no channel record before it declares",
                file=name,
                offset=pos,
                hint=_HINT.format(file=name),
            )
        out.messages.append(r)
    elif isinstance(r, Metadata):
        out.metadata.append(r)
    elif isinstance(r, Attachment):
        out.attachments.append(r)
    else:
        return
    out.order.append(r)


# ----------------------------------------------------------------------------------------------


@dataclass
class FrameChannel:
    """The raw CAN frames of one device on one bus (a ``FRAME_DTYPE`` array)."""

    device: str
    bus: str
    frames: np.ndarray


class Recording:
    """An exokit recording, read into memory (signals are decoded on first use).

    ``metadata``: the ``exokit`` metadata record (strings); ``session``: the decoded
    ``exokit.session`` record (effective manifest JSON, duration, writers) if present;
    ``events`` / ``params``: JSON objects in time order; ``problems``: what was recovered.
    """

    def __init__(self, path: str | Path, raw: RawRecords) -> None:
        self.path = str(path)
        self.raw = raw
        self.complete = raw.footer
        self.problems = list(raw.problems)
        metas = {m.name: dict(m.metadata) for m in raw.metadata}
        hint = _HINT.format(file=self.path)
        header = raw.header
        assert header is not None  # read_raw raises on a file without one
        if header.profile != fmt.PROFILE:
            raise RecordingError(
                "not an exokit recording",
                file=self.path,
                expected=f"MCAP profile {fmt.PROFILE!r}",
                found=repr(header.profile),
            )
        if fmt.META_NAME not in metas:
            raise RecordingError(
                "the recording has no exokit metadata record",
                file=self.path,
                offset=raw.good_until,
                hint=hint,
            )
        self.metadata: dict[str, str] = metas[fmt.META_NAME]
        try:
            version = int(self.metadata.get("format_version", "0"))
        except ValueError:
            version = -1
        if version > fmt.FORMAT_VERSION:
            raise RecordingError(
                f"recording format version {version} is newer than this exokit reads",
                file=self.path,
                expected=f"format version <= {fmt.FORMAT_VERSION}",
                found=str(version),
                hint="upgrade exokit to read it",
            )
        if version < 1:
            raise RecordingError(
                "unknown recording format version",
                file=self.path,
                expected=f"1..{fmt.FORMAT_VERSION}",
                found=repr(self.metadata.get("format_version")),
            )
        self.format_version = version
        #: ns: the log_time of session time 0 (version 1: 0, log_time was session time)
        self.epoch_ns = int(self.metadata.get("log_time_epoch_ns", "0") or 0)
        self.session: dict[str, Any] = {}
        if fmt.SESSION_META_NAME in metas:
            s = metas[fmt.SESSION_META_NAME]
            self.session = {k: _maybe_json(v) for k, v in s.items()}
        self.repairs = [dict(m.metadata) for m in raw.metadata if m.name == fmt.REPAIR_META_NAME]
        writers = self.session.get("writers") or {}
        self.signals: dict[str, SignalInfo] = {}
        self._sig_msgs: dict[str, list[Message]] = {}
        self._dlv_msgs: dict[str, list[Message]] = {}
        topic_of: dict[int, str] = {}
        frame_ch: dict[int, Channel] = {}
        for cid, ch in raw.channels.items():
            topic_of[cid] = ch.topic
            if ch.topic.startswith(fmt.SIGNAL_PREFIX):
                name = ch.topic[len(fmt.SIGNAL_PREFIX) :]
                md = ch.metadata
                w = writers.get(name) or [
                    md.get("writer", ""),
                    md.get("writer_kind", ""),
                    md.get("writer_plugin", ""),
                ]
                self.signals[name] = SignalInfo(
                    name,
                    md.get("unit", ""),
                    tuple(json.loads(md.get("shape", "[]"))),
                    float(md.get("sample_rate_hz", "nan")),
                    w[0],
                    w[1],
                    w[2],
                )
                self._sig_msgs[name] = []
            elif ch.topic.startswith(fmt.FRAMES_PREFIX):
                frame_ch[cid] = ch
        self.events: list[dict[str, Any]] = []
        self.params: list[dict[str, Any]] = []
        self.status: list[dict[str, Any]] = []
        self.summary: dict[str, Any] | None = None
        frames: dict[int, list[bytes]] = {}
        self.last_time = 0.0
        for m in raw.messages:
            topic = topic_of[m.channel_id]
            self.last_time = max(self.last_time, (m.log_time - self.epoch_ns) / 1e9)
            if topic.startswith(fmt.SIGNAL_PREFIX):
                self._sig_msgs[topic[len(fmt.SIGNAL_PREFIX) :]].append(m)
            elif topic.startswith(fmt.DELIVERY_PREFIX):
                self._dlv_msgs.setdefault(topic[len(fmt.DELIVERY_PREFIX) :], []).append(m)
            elif topic == fmt.EVENTS_TOPIC:
                self.events.append(json.loads(m.data))
            elif topic == fmt.PARAMS_TOPIC:
                self.params.append(json.loads(m.data))
            elif topic == fmt.RECORDER_TOPIC:
                self.status.append(json.loads(m.data))
            elif topic == fmt.SUMMARY_TOPIC:
                self.summary = json.loads(m.data)
            elif m.channel_id in frame_ch:
                frames.setdefault(m.channel_id, []).append(m.data)
        self.events.sort(key=lambda e: e["time"])
        self.params.sort(key=lambda e: e["time"])
        self._frame_parts = [(frame_ch[cid], chunks) for cid, chunks in frames.items()]
        self._frames: dict[str, FrameChannel] | None = None
        self._cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def frames(self) -> dict[str, FrameChannel]:
        """Raw CAN frames by channel key, decoded on first use (a signal replay needs none)."""
        if self._frames is None:
            out: dict[str, FrameChannel] = {}
            for ch, chunks in self._frame_parts:
                arr = np.concatenate([fmt.decode_frames(c) for c in chunks])
                out[ch.topic[len(fmt.FRAMES_PREFIX) :]] = FrameChannel(
                    ch.metadata.get("device", ""), ch.metadata.get("bus", ""), arr
                )
            self._frames = out
        return self._frames

    @frames.setter
    def frames(self, value: dict[str, FrameChannel]) -> None:
        self._frames = value

    # -- signals ---------------------------------------------------------------------------------
    def signal(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(times (n,) s, values (n, *shape)) of a recorded signal, in recording order."""
        if name not in self.signals:
            raise RecordingError(
                f"no signal {name!r} in the recording",
                file=self.path,
                expected="one of " + ", ".join(sorted(self.signals)),
            )
        if name not in self._cache:
            shape = self.signals[name].shape
            parts = []
            for m in self._sig_msgs[name]:
                try:
                    parts.append(fmt.decode_block(m.data, shape))
                except ValueError as exc:
                    raise RecordingError(f"signal {name!r}: {exc}", file=self.path) from None
            if parts:
                t = np.concatenate([p[0] for p in parts])
                v = np.concatenate([p[1] for p in parts])
            else:
                t, v = np.zeros(0), np.zeros((0, *shape))
            self._cache[name] = (t, v)
        return self._cache[name]

    def delivery(self, name: str) -> list[tuple[float, float, np.ndarray]]:
        """Recorded write ticks of a device output where the time rule does not hold:
        ``[(from, to, pairs (m, 2) of (tick time s, cumulative samples)), ...]``."""
        out = []
        for m in self._dlv_msgs.get(name, ()):
            a = np.frombuffer(m.data, dtype="<f8")
            out.append((float(a[0]), float(a[1]), a[2:].reshape(-1, 2)))
        return out

    def samples(self, name: str) -> int:
        return len(self.signal(name)[0])

    # -- session facts ---------------------------------------------------------------------------
    @property
    def base_rate(self) -> float:
        return float(self.metadata.get("base_rate_hz", "nan"))

    @property
    def seed(self) -> int:
        return int(self.metadata.get("seed", "0") or 0)

    def end_time(self) -> float:
        """Session time (s) the recording covers: ``session_end``, else its last data."""
        ends = [e["time"] for e in self.events if e["kind"] == "session_end"]
        if ends:
            return float(ends[-1])
        return self.last_time

    def skipped_ticks(self, base_rate: float, n_ticks: int) -> np.ndarray:
        """Ticks ``k`` (session time ``k / base_rate``) of ``[0, n_ticks)`` the recorded session
        did not run (``overrun: skip`` on a realtime clock), as the recording shows them.

        A tick ran if something was stamped with it: a sample on the tick grid of a signal
        with at most one sample per base tick, a tick of a ``/delivery`` note, an event or a
        parameter set. A signal written at most once per tick whose samples are on its own
        period's ticks (``base_rate / sample_rate`` ticks apart) for at least half of its
        span is *regular*: it says which ticks should have run (from its first to its last
        sample; for a signal written every tick, from tick 0 and, in a complete recording, to
        the end). A tick regular signals expect and nothing shows ran was skipped. Sorted int64
        array.
        """
        if not n_ticks or not (base_rate > 0):
            return np.zeros(0, dtype=np.int64)
        # the session's end and the recorder's summary (written last): nothing was lost
        complete = self.summary is not None and any(e["kind"] == "session_end" for e in self.events)
        ran: list[np.ndarray] = []
        expected: list[np.ndarray] = []
        for name, info in self.signals.items():
            sr = info.sample_rate
            if name.startswith("exokit.") or not (sr > 0) or sr > base_rate * (1 + 1e-9):
                continue
            t = self.signal(name)[0]
            if not len(t):
                continue
            x = t * base_rate
            k = np.round(x)
            k = k[np.abs(x - k) < 1e-6].astype(np.int64)
            if not len(k):
                continue
            ran.append(k)
            per = base_rate / sr
            p = round(per)
            if abs(per - p) > 1e-6:
                continue
            phase = int(np.bincount(k % p).argmax())
            # a session starts at tick 0: a signal written every tick expects it from there
            # (the ticks a late first tick skipped show nothing either)
            first = 0 if p == 1 else int(k[0]) + (phase - int(k[0])) % p
            last = n_ticks - 1 if complete and p == 1 else int(k[-1])
            span = np.arange(first, min(last, n_ticks - 1) + 1, p, dtype=np.int64)
            if len(span) and np.count_nonzero(k % p == phase) >= 0.5 * len(span):
                expected.append(span)
        if not expected:
            return np.zeros(0, dtype=np.int64)
        for dl in self._dlv_msgs:
            for _a, _b, pairs in self.delivery(dl):
                ran.append(np.round(pairs[:, 0] * base_rate).astype(np.int64))
        stamps = [e["time"] for e in (*self.events, *self.params) if "time" in e]
        if stamps:
            ran.append(np.round(np.asarray(stamps, dtype=np.float64) * base_rate).astype(np.int64))
        return np.setdiff1d(np.unique(np.concatenate(expected)), np.concatenate(ran))

    def faults(self) -> list[dict[str, Any]]:
        return [e for e in self.events if e["kind"] == "fault"]

    def dropped(self) -> int:
        """Messages the recorder reported dropping (0 if none)."""
        return max((int(s.get("dropped_messages", 0)) for s in self.status), default=0)


def _maybe_json(v: str) -> Any:
    try:
        return json.loads(v)
    except (ValueError, TypeError):
        return v


def open_recording(path: str | Path) -> Recording:
    """Read a recording (see the module docstring for what is recovered and what raises)."""
    return Recording(path, scan(path))
