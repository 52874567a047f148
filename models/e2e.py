"""End-to-end (E2E) protection of CAN frames: the CRC8 SAE J1850 every exokit DBC carries.

CRC8 SAE J1850 is polynomial 0x1D, init 0xFF, final XOR 0xFF, not reflected; it is computed
over every byte of the frame except the byte-aligned CRC byte, in order (``crc: none`` in a
driver's parameters for DBCs whose polynomial is unknown). The algorithm is crccheck's
``Crc8SaeJ1850`` (which cantools installs); the per-frame path uses a 256-entry lookup table
derived from it, since crccheck shifts bit by bit (~8x slower). The rolling and sample
counter checks live with the frame they guard (:class:`exokit_models.dbc_frames.RxFrame`).
"""

from __future__ import annotations

from collections.abc import Iterable

from cantools.database.can import Message as DbcMessage
from crccheck.crc import Crc8SaeJ1850

from exokit.errors import ManifestError

__all__ = ["CRC_KINDS", "J1850_TABLE", "crc8_j1850", "crc_byte", "crc_init_xor", "crc_over"]

#: Values of a driver's ``crc`` parameter.
CRC_KINDS = ("j1850", "none")


def _register_table() -> tuple[int, ...]:
    """Register after one input byte from register 0, for every byte: crccheck's CRC with
    init 0 and the final XOR undone (a non-reflected CRC8 needs nothing else)."""
    xor = Crc8SaeJ1850._xor_output
    return tuple(Crc8SaeJ1850.calc((b,), initvalue=0) ^ xor for b in range(256))


#: ``J1850_TABLE[r ^ byte]`` is the CRC register after ``byte`` from register ``r``.
J1850_TABLE = _register_table()
_INIT = Crc8SaeJ1850._initvalue
_XOR = Crc8SaeJ1850._xor_output


def crc_init_xor() -> tuple[int, int]:
    """The CRC8 J1850 register's initial value and final XOR (for compiled CRC code)."""
    return _INIT, _XOR


def crc8_j1850(data: Iterable[int]) -> int:
    """CRC8 SAE J1850 of ``data`` (crccheck's ``Crc8SaeJ1850``); ``b"123456789"`` -> 0x4B."""
    return Crc8SaeJ1850.calc(bytes(data))


def crc_over(data: bytes | bytearray, crc_index: int) -> int:
    """CRC8 J1850 over every byte of ``data`` except the CRC byte at ``crc_index``."""
    crc = _INIT
    table = J1850_TABLE
    for b in data[:crc_index]:
        crc = table[crc ^ b]
    for b in data[crc_index + 1 :]:
        crc = table[crc ^ b]
    return crc ^ _XOR


def crc_byte(msg: DbcMessage, crc_signal: str | None, where: str) -> int | None:
    """Index of the CRC byte of ``msg`` (signal ``crc_signal``), None if it has none; a CRC
    signal that is not a whole little-endian byte is a ManifestError naming ``where``."""
    if crc_signal is None:
        return None
    for s in msg.signals:
        if s.name == crc_signal:
            if s.length != 8 or s.start % 8 != 0 or s.byte_order != "little_endian":
                raise ManifestError(
                    f"CRC signal {crc_signal!r} of {msg.name!r} is not a whole byte",
                    path=where,
                    expected="an 8-bit, byte-aligned signal",
                    found=f"{s.start}|{s.length}",
                )
            return s.start // 8
    return None
