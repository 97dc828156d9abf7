"""A small FIT writer for tests: files as other vendors' watches write them
(the FIT SDK's layout: 14-byte header, definition and data messages, CRC).

Suunto writes each ``hrv`` message with one R-R value (``time`` is then a
single number, not a tuple) and manufacturer id 23; some devices write
timestamps as seconds since power-on (FIT relative time, < 0x10000000).
"""

import struct

_CRC = [0x0000, 0xCC01, 0xD801, 0x1400, 0xF001, 0x3C00, 0x2800, 0xE401,
        0xA001, 0x6C00, 0x7800, 0xB401, 0x5000, 0x9C01, 0x8801, 0x4400]

# base types: (code, struct format, size)
ENUM, UINT8, UINT16, UINT32 = (0x00, "B", 1), (0x02, "B", 1), (0x84, "H", 2), (0x86, "I", 4)


def crc16(data: bytes, crc: int = 0) -> int:
    for byte in data:
        for nibble in (byte & 0xF, byte >> 4):
            tmp = _CRC[crc & 0xF]
            crc = (crc >> 4) & 0x0FFF
            crc = crc ^ tmp ^ _CRC[nibble]
    return crc


def _definition(local: int, global_num: int, fields) -> bytes:
    out = struct.pack("<BBBHB", 0x40 | local, 0, 0, global_num, len(fields))
    for num, (code, _, size), count in fields:
        out += struct.pack("<BBB", num, size * count, code)
    return out


def _data(local: int, fields, values) -> bytes:
    out = struct.pack("<B", local)
    for (_, (_, fmt, _), count), v in zip(fields, values):
        vs = v if isinstance(v, (list, tuple)) else [v]
        out += struct.pack("<" + fmt * count, *vs)
    return out


def write_fit(path, hr, rr_s=(), start: int = 1_000_000_000, manufacturer: int = 23,
              rr_per_message: int = 1, bad_crc: bool = False) -> bytes:
    """A FIT activity: one record per second with ``hr`` values (bpm) from
    timestamp ``start`` (FIT seconds; below 0x10000000 is relative time),
    then ``hrv`` messages of ``rr_per_message`` R-R values (s) each."""
    body = b""
    file_id = [(0, ENUM, 1), (1, UINT16, 1), (2, UINT16, 1), (4, UINT32, 1)]
    body += _definition(0, 0, file_id) + _data(0, file_id, [4, manufacturer, 1, start])
    record = [(253, UINT32, 1), (3, UINT8, 1)]
    body += _definition(1, 20, record)
    for i, h in enumerate(hr):
        body += _data(1, record, [start + i, int(h)])
    if len(rr_s):
        hrv = [(0, UINT16, rr_per_message)]
        body += _definition(2, 78, hrv)
        rr = [int(round(x * 1000)) for x in rr_s]
        for i in range(0, len(rr) - len(rr) % rr_per_message, rr_per_message):
            body += _data(2, hrv, [rr[i:i + rr_per_message]])
    header = struct.pack("<BBHI4s", 14, 0x20, 2100, len(body), b".FIT")
    header += struct.pack("<H", crc16(header))
    crc = crc16(header + body) ^ (0xFFFF if bad_crc else 0)
    data = header + body + struct.pack("<H", crc)
    with open(path, "wb") as f:
        f.write(data)
    return data
