"""DYNAMIXEL Protocol 1.0 and 2.0 framing: checksum, CRC-16, byte stuffing, packet decoding.

Protocol 1.0 (e-Manual protocol1): ``FF FF ID LEN INST|ERR P… CHK`` with LEN = #params + 2 and
CHK = ~(ID + LEN + INST + ΣP) & 0xFF. Protocol 2.0 (e-Manual protocol2):
``FF FF FD 00 ID LEN_L LEN_H INST P… CRC_L CRC_H`` with LEN = #params + 3, the CRC-16 (poly
0x8005, init 0, no reflection) over everything before it, and ``FF FF FD`` inside INST…params
followed by a stuffed ``FD`` (LEN and CRC count the stuffed bytes). A status packet is an
instruction packet whose INST is 0x55 (2.0) and whose first parameter is the error byte; on 1.0
the error byte takes INST's place.

>>> encode(1.0, 1, PING).hex(" ")
'ff ff 01 02 01 fb'
>>> encode(2.0, 1, PING).hex(" ")
'ff ff fd 00 01 03 00 01 19 4e'
"""
from dataclasses import dataclass

PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, CLEAR = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10
STATUS, SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = 0x55, 0x82, 0x83, 0x92, 0x93
BROADCAST_ID = 0xFE
P1_HEADER = b"\xff\xff"
P2_HEADER = b"\xff\xff\xfd\x00"
P2_STUFF_PATTERN = b"\xff\xff\xfd"


class PacketError(ValueError):
    """Parameters that do not fit the instruction's layout."""


# --- Protocol 1.0 -------------------------------------------------------------------------
def checksum(body):
    """Protocol 1.0 checksum of ID, LEN, INST/ERR and the parameters."""
    return ~sum(body) & 0xFF


def _encode_p1(dxl_id, code, params):
    body = bytes([dxl_id, len(params) + 2, code]) + bytes(params)
    if len(params) + 2 > 0xFF:
        raise PacketError(f"a Protocol 1.0 packet holds at most 253 parameters, not {len(params)}")
    return P1_HEADER + body + bytes([checksum(body)])


# --- Protocol 2.0 -------------------------------------------------------------------------
def _crc_table():
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return table


_CRC_TABLE = _crc_table()


def crc16(data):
    """CRC-16 of Protocol 2.0 (the e-Manual's update_crc; poly 0x8005, init 0)."""
    crc = 0
    for byte in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(data):
    """Insert ``FD`` after every ``FF FF FD`` of the instruction-and-parameter field."""
    out = bytearray()
    for i, byte in enumerate(data):
        out.append(byte)
        if byte == 0xFD and i >= 2 and data[i - 1] == 0xFF and data[i - 2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(data):
    """Remove the stuffed ``FD`` of each ``FF FF FD FD``."""
    return bytes(data).replace(b"\xff\xff\xfd\xfd", P2_STUFF_PATTERN)


def _encode_p2(dxl_id, instruction, params):
    field = stuff(bytes([instruction]) + bytes(params))
    length = len(field) + 2
    if length > 0xFFFF:
        raise PacketError(f"a Protocol 2.0 packet of {len(params)} parameters is too long")
    head = P2_HEADER + bytes([dxl_id, length & 0xFF, length >> 8]) + field
    crc = crc16(head)
    return head + bytes([crc & 0xFF, crc >> 8])


def encode(protocol, dxl_id, instruction, params=b""):
    """An instruction packet."""
    return _encode_p1(dxl_id, instruction, params) if protocol == 1.0 else _encode_p2(dxl_id, instruction, params)


def encode_status(protocol, dxl_id, error, params=b""):
    """A status packet with its error byte."""
    if protocol == 1.0:
        return _encode_p1(dxl_id, error, params)
    return _encode_p2(dxl_id, STATUS, bytes([error]) + bytes(params))


# --- decoding -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Packet:
    """A decoded packet. ``code`` is INST (or ERR of a 1.0 status); ``valid`` is False when the
    checksum/CRC does not match, in which case ``code`` and ``params`` are unreliable."""
    protocol: float
    id: int
    code: int
    params: bytes
    valid: bool = True
    size: int = 0              # bytes on the wire, header to checksum

    @property
    def error(self):
        """Error byte of a status packet."""
        return self.code if self.protocol == 1.0 else self.params[0]

    @property
    def data(self):
        """Parameters of a status packet after its error byte."""
        return self.params if self.protocol == 1.0 else self.params[1:]


class Decoder:
    """Splits a byte stream into packets of one protocol, resynchronising on the header.

    >>> d = Decoder(1.0)
    >>> [p.id for p in d.feed(bytes.fromhex("00 ff ff 01 02 00 fc ff"))]
    [1]
    """

    def __init__(self, protocol):
        if protocol not in (1.0, 2.0):
            raise ValueError(f"protocol must be 1.0 or 2.0, got {protocol!r}")
        self.protocol = protocol
        self._buf = bytearray()

    @property
    def pending(self):
        """Bytes of an incomplete packet waiting for the rest."""
        return len(self._buf)

    def clear(self):
        self._buf.clear()

    def feed(self, data):
        self._buf.extend(data)
        out = []
        while True:
            packet = self._next_p1() if self.protocol == 1.0 else self._next_p2()
            if packet is None:
                return out
            out.append(packet)

    def _skip_to(self, header):
        i = self._buf.find(header)
        if i < 0:
            keep = len(header) - 1          # a header may be split over two reads
            tail = self._buf[-keep:]
            while tail and not header.startswith(bytes(tail)):
                tail = tail[1:]
            self._buf[:] = tail
            return False
        del self._buf[:i]
        return True

    def _next_p1(self):
        buf = self._buf
        while self._skip_to(P1_HEADER):
            if len(buf) < 4:
                return None
            if buf[2] == 0xFF or buf[3] < 2:     # a third FF (header still to come) or no room for INST
                del buf[0]
                continue
            total = 4 + buf[3]
            if len(buf) < total:
                return None
            frame = bytes(buf[:total])
            del buf[:total]
            valid = checksum(frame[2:-1]) == frame[-1]
            return Packet(1.0, frame[2], frame[4], frame[5:-1], valid, total)
        return None

    def _next_p2(self):
        buf = self._buf
        while self._skip_to(P2_STUFF_PATTERN):
            if len(buf) < 7:
                return None
            length = buf[5] | buf[6] << 8
            if buf[3] != 0x00 or buf[4] in (0xFD, 0xFF) or length < 3:
                del buf[0]
                continue
            total = 7 + length
            if len(buf) < total:
                return None
            frame = bytes(buf[:total])
            del buf[:total]
            valid = crc16(frame[:-2]) == (frame[-2] | frame[-1] << 8)
            field = unstuff(frame[7:-2]) if valid else frame[7:-2]
            return Packet(2.0, frame[4], field[0], field[1:], valid, total)
        return None


# --- instruction parameters ---------------------------------------------------------------
def _word(params, i):
    return params[i] | params[i + 1] << 8


def parse_read(protocol, params):
    """(address, length) of a READ."""
    if protocol == 1.0:
        if len(params) != 2:
            raise PacketError("READ takes 2 parameters on Protocol 1.0")
        return params[0], params[1]
    if len(params) != 4:
        raise PacketError("READ takes 4 parameters on Protocol 2.0")
    return _word(params, 0), _word(params, 2)


def parse_write(protocol, params):
    """(address, data) of a WRITE or REG_WRITE."""
    n = 1 if protocol == 1.0 else 2
    if len(params) <= n:
        raise PacketError("WRITE needs an address and at least one data byte")
    return (params[0] if n == 1 else _word(params, 0)), bytes(params[n:])


def parse_sync_write(protocol, params):
    """(address, length, [(id, data), …]) of a SYNC_WRITE."""
    if protocol == 1.0:
        if len(params) < 2:
            raise PacketError("SYNC_WRITE needs an address and a length")
        address, length, rest = params[0], params[1], params[2:]
    else:
        if len(params) < 4:
            raise PacketError("SYNC_WRITE needs an address and a length")
        address, length, rest = _word(params, 0), _word(params, 2), params[4:]
    if length == 0 or len(rest) % (length + 1):
        raise PacketError(f"SYNC_WRITE data of {len(rest)} bytes is not a whole number of {length + 1}-byte entries")
    return address, length, [(rest[i], bytes(rest[i + 1:i + 1 + length])) for i in range(0, len(rest), length + 1)]


def parse_sync_read(params):
    """(address, length, [id, …]) of a 2.0 SYNC_READ."""
    if len(params) < 5:
        raise PacketError("SYNC_READ needs an address, a length and at least one ID")
    return _word(params, 0), _word(params, 2), list(params[4:])


def parse_bulk_read(protocol, params):
    """[(id, address, length), …] of a BULK_READ, in request order."""
    if protocol == 1.0:
        if len(params) < 4 or params[0] != 0x00 or (len(params) - 1) % 3:
            raise PacketError("BULK_READ takes 0x00 then (length, id, address) triples on Protocol 1.0")
        return [(params[i + 1], params[i + 2], params[i]) for i in range(1, len(params), 3)]
    if not params or len(params) % 5:
        raise PacketError("BULK_READ takes (id, address, length) 5-byte entries on Protocol 2.0")
    return [(params[i], _word(params, i + 1), _word(params, i + 3)) for i in range(0, len(params), 5)]


def parse_bulk_write(params):
    """[(id, address, data), …] of a 2.0 BULK_WRITE."""
    out, i = [], 0
    while i < len(params):
        if i + 5 > len(params):
            raise PacketError("BULK_WRITE entry cut short")
        length = _word(params, i + 3)
        data = bytes(params[i + 5:i + 5 + length])
        if len(data) != length:
            raise PacketError("BULK_WRITE entry cut short")
        out.append((params[i], _word(params, i + 1), data))
        i += 5 + length
    return out
