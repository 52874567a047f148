"""Raw CAN frames and the python-can messages built from them, shared by drivers and twins.

A raw frame is ``(key, data, timestamp)``: its key is the id, with ``EXTENDED_KEY`` set for an
extended id and ``ERROR_KEY`` for an error frame. The session's exosim fast path queues frames
in this form; :func:`key_message` turns one into the ``can.Message`` python-can would give."""

from __future__ import annotations

from typing import Any

import can

__all__ = ["ERROR_KEY", "EXTENDED_KEY", "ID_MASK", "key_message"]

#: key bit of an extended id (a raw frame's key is ``id | EXTENDED_KEY`` then)
EXTENDED_KEY = 1 << 29
#: key bit of an error frame (its id is the error class, as python-can's)
ERROR_KEY = 1 << 30
#: the id bits of a key
ID_MASK = 0x1FFFFFFF

_new_message = can.Message.__new__


def key_message(
    key: int,
    data: bytes | bytearray,
    timestamp: float = 0.0,
    channel: Any = None,
    is_rx: bool = True,
) -> can.Message:
    """The classic data frame of ``key`` and ``data`` as a ``can.Message``, without the
    constructor's argument checks (the per-frame path: the id and a payload of at most 8
    bytes are valid by construction). The data are copied, so the caller may reuse its
    buffer."""
    msg = _new_message(can.Message)
    msg.timestamp = timestamp
    msg.arbitration_id = key & ID_MASK
    msg.is_extended_id = bool(key & EXTENDED_KEY)
    msg.is_remote_frame = msg.is_error_frame = msg.is_fd = False
    msg.bitrate_switch = msg.error_state_indicator = False
    msg.is_rx = is_rx
    msg.channel = channel
    msg.data = bytearray(data)
    msg.dlc = len(data)
    return msg
