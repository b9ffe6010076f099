"""Packet codecs against the ROBOTIS e-Manual's published packets (protocol1.md, protocol2.md),
and against the bytes the real dynamixel_sdk writes and parses on a pty."""
import os
import select
import tty

import dynamixel_sdk as sdk
import pytest
from hypothesis import given, settings, strategies as st

from modbot_control.dxl import protocol as p


def hx(text):
    return bytes.fromhex(text)


P2H = "ff ff fd 00"

# (instruction packet, status packets) from the e-Manual, Protocol 1.0
P1_EXAMPLES = {
    "ping": ("ff ff 01 02 01 fb", ["ff ff 01 02 00 fc"]),
    "read temperature": ("ff ff 01 04 02 2b 01 cc", ["ff ff 01 03 00 20 db"]),
    "write checksum example": ("ff ff 01 05 03 0c 64 aa dc", []),
    "broadcast write ID": ("ff ff fe 04 03 03 01 f6", []),
    "reg write": ("ff ff 01 05 04 1e f4 01 e2", ["ff ff 01 02 00 fc"]),
    "action": ("ff ff fe 02 05 fa", []),
    "factory reset": ("ff ff 00 02 06 f7", ["ff ff 00 02 00 fd"]),
    "sync write": ("ff ff fe 0e 83 1e 04 00 10 00 50 01 01 20 02 60 03 67", []),
    "bulk read": ("ff ff fe 09 92 00 02 01 1e 02 02 24 1d", ["ff ff 01 04 00 00 80 7a", "ff ff 02 04 00 00 80 79"]),
}

# Protocol 2.0 (the header FF FF FD 00 is left out of the table)
P2_EXAMPLES = {
    "ping": ("01 03 00 01 19 4e", ["01 07 00 55 00 06 04 26 65 5d"]),
    "broadcast ping": ("fe 03 00 01 31 42", ["01 07 00 55 00 06 04 26 65 5d", "02 07 00 55 00 06 04 26 6f 6d"]),
    "read": ("01 07 00 02 84 00 04 00 1d 15", ["01 08 00 55 00 a6 00 00 00 8c c0"]),
    "write": ("01 09 00 03 74 00 00 02 00 00 ca 89", ["01 04 00 55 00 a1 0c"]),
    "reg write": ("01 09 00 04 68 00 c8 00 00 00 ae 8e", ["01 04 00 55 00 a1 0c"]),
    "action": ("01 03 00 05 02 ce", ["01 04 00 55 00 a1 0c"]),
    "factory reset": ("01 04 00 06 01 a1 e6", ["01 04 00 55 00 a1 0c"]),
    "reboot": ("01 03 00 08 2f 4e", ["01 04 00 55 00 a1 0c"]),
    "clear": ("01 08 00 10 01 44 58 4c 22 b1 dc", ["01 04 00 55 00 a1 0c"]),
    "sync read": ("fe 09 00 82 84 00 04 00 01 02 ce fa",
                  ["01 08 00 55 00 a6 00 00 00 8c c0", "02 08 00 55 00 1f 08 00 00 ba be"]),
    "sync write": ("fe 11 00 83 74 00 04 00 01 96 00 00 00 02 aa 00 00 00 82 87", []),
    "bulk read": ("fe 0d 00 92 01 90 00 02 00 02 92 00 01 00 1a 05",
                  ["01 06 00 55 00 77 00 c3 69", "02 05 00 55 00 24 8b a9"]),
    "bulk write": ("fe 10 00 93 01 20 00 02 00 a0 00 02 1f 00 01 00 50 b7 68", []),
}


def decode_one(protocol, data):
    packets = p.Decoder(protocol).feed(data)
    assert len(packets) == 1
    return packets[0]


@pytest.mark.parametrize("name", P1_EXAMPLES)
def test_p1_manual_packets(name):
    instruction, statuses = P1_EXAMPLES[name]
    wire = hx(instruction)
    packet = decode_one(1.0, wire)
    assert packet.valid and packet.size == len(wire)
    assert p.encode(1.0, packet.id, packet.code, packet.params) == wire
    for text in statuses:
        status = decode_one(1.0, hx(text))
        assert status.valid
        assert p.encode_status(1.0, status.id, status.error, status.data) == hx(text)


@pytest.mark.parametrize("name", P2_EXAMPLES)
def test_p2_manual_packets(name):
    instruction, statuses = P2_EXAMPLES[name]
    wire = hx(P2H + instruction)
    packet = decode_one(2.0, wire)
    assert packet.valid
    assert p.encode(2.0, packet.id, packet.code, packet.params) == wire
    for text in statuses:
        status = decode_one(2.0, hx(P2H + text))
        assert status.valid and status.code == p.STATUS and status.error == 0
        assert p.encode_status(2.0, status.id, status.error, status.data) == hx(P2H + text)


def manual(protocol, name, status=None):
    """The parameters of an e-Manual example packet (the instruction, or its n-th status packet)."""
    examples = P1_EXAMPLES if protocol == 1.0 else P2_EXAMPLES
    text = examples[name][0] if status is None else examples[name][1][status]
    return decode_one(protocol, hx(text if protocol == 1.0 else P2H + text))


def test_manual_packet_semantics():
    assert p.parse_read(1.0, manual(1.0, "read temperature").params) == (43, 1)
    assert p.parse_sync_write(1.0, manual(1.0, "sync write").params) == \
        (30, 4, [(0, bytes([0x10, 0x00, 0x50, 0x01])), (1, bytes([0x20, 0x02, 0x60, 0x03]))])
    assert p.parse_bulk_read(1.0, manual(1.0, "bulk read").params) == [(1, 30, 2), (2, 36, 2)]
    assert p.parse_read(2.0, manual(2.0, "read").params) == (132, 4)
    assert p.parse_write(2.0, manual(2.0, "write").params) == (116, (512).to_bytes(4, "little"))
    assert p.parse_sync_read(manual(2.0, "sync read").params) == (132, 4, [1, 2])
    assert p.parse_sync_write(2.0, manual(2.0, "sync write").params) == \
        (116, 4, [(1, (150).to_bytes(4, "little")), (2, (170).to_bytes(4, "little"))])
    assert p.parse_bulk_read(2.0, manual(2.0, "bulk read").params) == [(1, 144, 2), (2, 146, 1)]
    assert p.parse_bulk_write(manual(2.0, "bulk write").params) == \
        [(1, 32, bytes([0xA0, 0x00])), (2, 31, bytes([0x50]))]
    assert manual(2.0, "ping", 0).data == bytes([0x06, 0x04, 0x26])      # XM430-W210: model 1030, firmware 38
    error = decode_one(1.0, hx("ff ff 01 02 24 d8"))                    # "overload and overheating" example
    assert error.valid and error.error == 0x24


def test_malformed_parameters_raise():
    with pytest.raises(p.PacketError):
        p.parse_read(2.0, b"\x84\x00\x04")
    with pytest.raises(p.PacketError):
        p.parse_sync_write(2.0, b"\x74\x00\x04\x00\x01\x96")
    with pytest.raises(p.PacketError):
        p.parse_bulk_read(1.0, b"\x01\x02\x01\x1e")


def test_decoder_resynchronises_on_noise_and_split_reads():
    stream = b"\x00\xff\x13" + hx(P2H + P2_EXAMPLES["read"][1][0]) + hx(P2H + P2_EXAMPLES["write"][1][0])
    decoder = p.Decoder(2.0)
    got = []
    for byte in stream:
        got += decoder.feed(bytes([byte]))
    assert [(q.id, q.valid, q.data) for q in got] == [(1, True, bytes([0xA6, 0, 0, 0])), (1, True, b"")]
    assert decoder.pending == 0


def test_corrupt_crc_and_checksum_are_flagged():
    bad = bytearray(hx(P2H + P2_EXAMPLES["read"][1][0]))
    bad[-1] ^= 0x01
    assert not decode_one(2.0, bytes(bad)).valid
    bad = bytearray(hx(P1_EXAMPLES["ping"][1][0]))
    bad[-1] ^= 0x10
    assert not decode_one(1.0, bytes(bad)).valid


def test_byte_stuffing_example():
    # writing FF FF FD xx to four bytes: the manual's rule adds an FD, LEN counts it
    wire = p.encode(2.0, 1, p.WRITE, bytes([0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x00]))
    assert wire[5] == 3 + 6 + 1 and wire[7:15] == bytes([0x03, 0x74, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x00])
    packet = decode_one(2.0, wire)
    assert packet.params == bytes([0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x00])


# --- property tests against the real SDK --------------------------------------------------
payloads = st.binary(max_size=40) | st.lists(st.sampled_from([0xFF, 0xFD, 0x00]), max_size=40).map(bytes)


@given(payloads)
def test_stuffing_matches_the_sdk(payload):
    ph = sdk.Protocol2PacketHandler()
    field = bytes([p.WRITE]) + payload
    packet = list(p.P2_HEADER) + [1, (len(field) + 2) & 0xFF, (len(field) + 2) >> 8] + list(field) + [0, 0]
    stuffed = ph.addStuffing(list(packet))
    assert bytes(stuffed[7:-2]) == p.stuff(field)
    assert p.unstuff(p.stuff(field)) == field


@given(st.binary(max_size=300))
def test_crc_matches_the_sdk_table(data):
    assert p.crc16(data) == sdk.Protocol2PacketHandler().updateCRC(0, list(data), len(data))


@pytest.fixture(scope="module")
def sdk_on_pty():
    """The SDK's PortHandler on a pty slave; we hold the master (the bus side)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    port = sdk.PortHandler(os.ttyname(slave))
    assert port.openPort()
    yield port, master
    port.closePort()
    os.close(master)
    os.close(slave)


def read_packet(master, protocol):
    """The bytes of the next whole packet the SDK wrote (waits at most 1 s)."""
    decoder, data = p.Decoder(protocol), b""
    while select.select([master], [], [], 1.0)[0]:
        chunk = os.read(master, 4096)
        data += chunk
        if decoder.feed(chunk):
            return data
    raise AssertionError(f"no whole packet from the SDK, got {data.hex(' ')}")


ids = st.integers(0, 0xFC)


@settings(max_examples=60, deadline=None)
@given(protocol=st.sampled_from([1.0, 2.0]), dxl_id=ids, address=st.integers(0, 0xFF),
       data=st.lists(st.integers(0, 255), min_size=1, max_size=20))
def test_sdk_write_packets_decode(sdk_on_pty, protocol, dxl_id, address, data):
    port, master = sdk_on_pty
    ph = sdk.PacketHandler(protocol)
    assert ph.writeTxOnly(port, dxl_id, address, len(data), list(data)) == sdk.COMM_SUCCESS
    wire = read_packet(master, protocol)
    packet = decode_one(protocol, wire)
    assert packet.valid and (packet.id, packet.code) == (dxl_id, p.WRITE)
    assert p.parse_write(protocol, packet.params) == (address, bytes(data))
    assert p.encode(protocol, dxl_id, p.WRITE, packet.params) == wire


@settings(max_examples=40, deadline=None)
@given(dxl_ids=st.lists(ids, min_size=1, max_size=8, unique=True), address=st.integers(0, 600),
       length=st.integers(1, 12), protocol=st.sampled_from([1.0, 2.0]))
def test_sdk_group_packets_decode(sdk_on_pty, dxl_ids, address, length, protocol):
    port, master = sdk_on_pty
    ph = sdk.PacketHandler(protocol)
    if protocol == 1.0:
        address &= 0xFF
    writer = sdk.GroupSyncWrite(port, ph, address, length)
    for i in dxl_ids:
        writer.addParam(i, [i & 0xFF] * length)
    assert writer.txPacket() == sdk.COMM_SUCCESS
    packet = decode_one(protocol, read_packet(master, protocol))
    assert p.parse_sync_write(protocol, packet.params) == (address, length, [(i, bytes([i]) * length) for i in dxl_ids])
    if protocol == 2.0:
        reader = sdk.GroupSyncRead(port, ph, address, length)
        for i in dxl_ids:
            reader.addParam(i)
        assert reader.txPacket() == sdk.COMM_SUCCESS
        port.is_using = False                   # no servo answers here
        packet = decode_one(2.0, read_packet(master, 2.0))
        assert (packet.id, packet.code) == (p.BROADCAST_ID, p.SYNC_READ)
        assert p.parse_sync_read(packet.params) == (address, length, dxl_ids)


@settings(max_examples=60, deadline=None)
@given(protocol=st.sampled_from([1.0, 2.0]), dxl_id=ids, data=st.binary(min_size=1, max_size=16))
def test_sdk_reads_our_status_packets(sdk_on_pty, protocol, dxl_id, data):
    """A status packet we encode is accepted, with its data, by the SDK's own receiver."""
    port, master = sdk_on_pty
    ph = sdk.PacketHandler(protocol)
    assert ph.readTx(port, dxl_id, 0x24, len(data)) == sdk.COMM_SUCCESS
    read_packet(master, protocol)
    os.write(master, p.encode_status(protocol, dxl_id, 0, data))
    got, result, error = ph.readRx(port, dxl_id, len(data))
    assert (result, error, bytes(got)) == (sdk.COMM_SUCCESS, 0, data)
