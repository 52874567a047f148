"""DBC frame codecs compiled to straight-line Python: one function per frame layout.

:class:`exokit_models.dbc_frames.TxFrame` and :class:`~exokit_models.dbc_frames.RxFrame`
walk their precomputed integer layout signal by signal and run the CRC8 over a byte
buffer. On the per-frame path of a simulated session (issue 18: every sensor frame of
every tick passes both) that loop, the dictionary look-ups and the buffer cost more than
the arithmetic, so for a little-endian integer layout (every exokit DBC) this module
writes the frame's code out -- each signal's shift and mask, the counter, the CRC8 table
steps over the frame's integer -- and compiles it once per frame, as ``namedtuple`` and
``dataclasses`` compile their generated methods.

Same results by construction, and checked against the generic code in the tests:

* :func:`compile_pack` gives ``pack(raw, counter=None) -> bytes``, the bytes of
  ``TxFrame.pack``; anything it does not handle itself (a value outside its bits, a
  counter that is not an int) goes to the generic ``TxFrame._pack_slow``, which packs or
  raises what it always did.
* :func:`compile_decode` gives ``decode(data) -> {signal: raw}``, ``FrameCodec.decode``'s
  dictionary built in one expression.
* :func:`compile_accept` gives ``accept(data, now) -> {signal: value}``: every check of
  ``RxFrame.accept_data`` is evaluated before any state changes, and a payload that fails
  one (or whose length is not the DBC's) is handed to the generic ``RxFrame.check`` so the
  fault raised, with its message, is the one it always was.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from exokit_models.e2e import J1850_TABLE, crc_init_xor

if TYPE_CHECKING:
    from exokit_models.dbc_frames import FrameCodec, RxFrame, TxFrame

__all__ = ["compile_accept", "compile_decode", "compile_pack"]

_MISSING = object()


def _crc_lines(length: int, crc_index: int, buf: str) -> list[str]:
    """Lines computing ``crc`` (final XOR applied) over the bytes of the buffer ``buf``
    (``length`` bytes) except byte ``crc_index``, in byte order, as ``e2e.crc_over`` does:
    the bytes unpacked into locals, the table steps nested in one expression."""
    init, xor = crc_init_xor()
    names = [f"b{j}" if j != crc_index else "_" for j in range(length)]
    expr = str(init)
    for j in range(length):
        if j != crc_index:
            expr = f"T[{expr} ^ b{j}]"
    return [", ".join(names) + ("," if length == 1 else "") + f" = {buf}", f"crc = {expr} ^ {xor}"]


def _build(name: str, src: str, env: dict[str, Any]) -> Callable[..., Any]:
    ns: dict[str, Any] = {}
    exec(compile(src, f"<exokit_models.dbc_compiled {name}>", "exec"), env, ns)
    return ns["make"]()


def compile_decode(codec: FrameCodec) -> Callable[[bytes | bytearray], dict[str, int]] | None:
    """``decode(data) -> {signal: raw integer}`` of an integer layout (``FrameCodec.decode``:
    the first ``length`` bytes, each field shifted, masked and sign-extended) as one dict
    display, or None for a layout cantools decodes."""
    if not codec.fast:
        return None
    items = []
    for name, start, mask, sign, _lo, _hi in codec._fields:
        v = f"(x >> {start}) & {mask}" if start else f"x & {mask}"
        items.append(f"{name!r}: (({v}) ^ {sign}) - {sign}" if sign else f"{name!r}: {v}")
    src = (
        "def make():\n"
        "    def decode(data):\n"
        f"        x = int.from_bytes(data[:{codec.length}], 'little')\n"
        "        return {" + ", ".join(items) + "}\n"
        "    return decode\n"
    )
    return _build(codec.message.name, src, {})


def compile_pack(tx: TxFrame) -> Callable[..., bytes] | None:
    """``pack(raw, counter=None)`` of ``tx`` as straight-line code, or None when the frame
    has no integer layout (then ``TxFrame.pack`` walks cantools' encoder)."""
    layout = tx._layout
    if layout is None:
        return None
    length = tx.codec.length
    csig, cbits = tx.counter_signal, tx._counter_bits
    crc_index = tx.crc_index
    body = ["def pack(raw, counter=None):", "    get = raw.get", "    x = 0"]
    for name, (start, mask, lo, hi) in layout.items():
        if name == csig:
            continue
        body += [
            f"    v = get({name!r}, MISSING)",
            "    if v is not MISSING:",
            "        if type(v) is not int:",
            "            v = round(v)",
            f"        if not {lo} <= v <= {hi}:",
            "            return slow(raw, counter)",
        ]
        body.append(f"        x |= (v & {mask}) << {start}")
    if csig is not None and cbits is not None:
        start, mask, lo, hi = cbits
        body += [
            "    c = tx.counter if counter is None else counter",
            f"    if type(c) is not int or not {lo} <= c <= {hi}:",
            "        return slow(raw, counter)",
            f"    x |= (c & {mask}) << {start}",
            f"    tx.counter = (c + 1) % {tx.counter_mod}",
        ]
    if crc_index is not None:  # the CRC byte replaces whatever the signals put there
        body.append(f"    d = x.to_bytes({length}, 'little')")
        body += ["    " + line for line in _crc_lines(length, crc_index, "d")]
        shift = 8 * crc_index
        body.append(f"    x = (x & {~(255 << shift)}) | (crc << {shift})")
    body.append(f"    return x.to_bytes({length}, 'little')")
    src = "def make():\n" + "\n".join("    " + line for line in body) + "\n    return pack\n"
    env = {"tx": tx, "slow": tx._pack_slow, "MISSING": _MISSING, "T": J1850_TABLE}
    return _build(tx.name, src, env)


def compile_accept(rx: RxFrame) -> Callable[[bytes | bytearray, float], dict[str, float]] | None:
    """``accept(data, now)`` of ``rx`` as straight-line code, or None when the frame has
    no integer layout (then ``RxFrame.check`` decodes through cantools)."""
    codec = rx.codec
    if not codec.fast:
        return None
    fields = {f[0]: f[1:4] for f in codec._fields}  # name -> start, mask, sign
    length = rx.length
    local: dict[str, str] = {}

    def field(name: str) -> str:
        """A local holding the raw value of signal ``name`` (decoded once)."""
        if name in local:
            return local[name]
        var = f"r{len(local)}"
        local[name] = var
        start, mask, sign = fields[name]
        expr = f"(x >> {start}) & {mask}" if start else f"x & {mask}"
        lines.append(f"    {var} = {expr}")
        if sign:
            lines.append(f"    if {var} & {sign}:")
            lines.append(f"        {var} -= {sign << 1}")
        return var

    lines = [
        "def accept(data, now):",
        f"    if len(data) != {length}:",
        "        return check(data, now)",
        "    x = int.from_bytes(data, 'little')",
    ]
    if rx.crc_index is not None:
        lines += ["    " + line for line in _crc_lines(length, rx.crc_index, "data")]
        lines += [f"    if crc != data[{rx.crc_index}]:", "        return check(data, now)"]
    if rx.counter_signal is not None:
        c = field(rx.counter_signal)
        lines += [
            "    last = rx.last_counter",
            "    if last is not None:",
            f"        d = ({c} - last) % {rx.counter_mod}",
            f"        if d == 0 or d - 1 > {rx.max_lost}:",
            "            return check(data, now)",
        ]
    if rx.seq_signal is not None:
        s = field(rx.seq_signal)
        lines += [f"    if {s} == rx.last_seq:", "        return check(data, now)"]
    for n in rx.status_signals:
        lines += [f"    if {field(n)}:", "        return check(data, now)"]
    env: dict[str, Any] = {"rx": rx, "check": rx.check, "isnan": math.isnan}
    values = []
    for j, (n, invalid, k, o, lim) in enumerate(rx._plan):
        r = field(n)
        if invalid:
            env[f"BAD{j}"] = frozenset(invalid)
            lines += [f"    if {r} in BAD{j}:", "        return check(data, now)"]
        env[f"K{j}"], env[f"O{j}"] = k, o
        lines.append(f"    v{j} = {r} * K{j} + O{j}")
        if lim is None:
            lines += [f"    if v{j} != v{j}:", "        return check(data, now)"]
        else:  # a NaN fails the range test too
            env[f"LO{j}"], env[f"HI{j}"] = lim
            lines += [f"    if not LO{j} <= v{j} <= HI{j}:", "        return check(data, now)"]
        values.append(f"{n!r}: v{j}")
    lines.append("    values = {" + ", ".join(values) + "}")
    lines += [
        "    steps = rx.max_step",
        "    prev = rx.last_values",
        "    if steps and prev is not None:",
        "        for n, step in steps.items():",
        "            if abs(values[n] - prev[n]) > step:",
        "                return check(data, now)",
    ]
    key = "(" + "".join(f"{field(n)}, " for n in rx.data) + ")"
    lines += [
        "    if rx.stuck_frames:",
        f"        key = {key}",
        "        same = rx.same_count + 1 if key == rx.last_raw else 0",
        "        if same >= rx.stuck_frames:",
        "            return check(data, now)",
        "        rx.same_count = same",
        "        rx.last_raw = key",
    ]
    if rx.counter_signal is not None:
        lines.append(f"    rx.last_counter = {local[rx.counter_signal]}")
    if rx.seq_signal is not None:
        lines.append(f"    rx.last_seq = {local[rx.seq_signal]}")
    lines += [
        "    rx.last_values = values",
        "    rx.last_time = now",
        "    rx.frames += 1",
        "    return values",
    ]
    env["T"] = J1850_TABLE
    src = "def make():\n" + "\n".join("    " + line for line in lines) + "\n    return accept\n"
    return _build(rx.name, src, env)
