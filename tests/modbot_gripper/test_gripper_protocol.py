"""Protocol v1: every packet round-trips, frames survive garbage, corruption is never accepted."""
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modbot_gripper import GripperError
from modbot_gripper import protocol as p

ddeg = st.integers(0, 1800).map(lambda v: v / 10.0)
amps = st.integers(1, 65534).map(lambda v: v / 1000.0)
states = st.builds(p.State, ddeg, ddeg, st.integers(-32768, 32767).map(lambda v: v / 1000.0), amps,
                   st.booleans(), st.booleans(), st.booleans(), st.integers(0, 2**32 - 1).map(lambda v: v / 1000.0))
packets = st.one_of(
    st.just(p.Ping()), st.just(p.Read()), st.just(p.Home()),
    st.builds(p.Write, ddeg, st.none() | amps),
    st.builds(p.Info, st.integers(0, 255), st.tuples(st.integers(0, 255), st.integers(0, 255)),
              st.integers(0, 65535).map(lambda v: v / 10.0), ddeg, ddeg),
    states,
    st.builds(p.Nack, st.integers(0, 255), st.integers(0, 255)),
)


@given(packets)
def test_every_packet_type_round_trips(packet):
    assert p.decode(p.encode(packet)) == packet


def test_the_docstring_examples_are_the_real_bytes():
    write = p.encode(p.Write(90.0, 0.5))
    state = p.encode(p.State(114.3, 110.0, 1.234, 0.5, True, False, False, 1.0))
    assert write.hex(" ").upper() in p.__doc__
    assert state.hex(" ").upper() in p.__doc__
    assert write == bytes.fromhex("FFFD05 02 8403 F401 DA")      # LEN 5 = TYPE + 4 payload bytes


def test_crc8_is_the_documented_variant():
    assert p.crc8(b"123456789") == 0xF4              # CRC-8/SMBUS check value
    assert p.crc8(b"") == 0


def test_write_keeps_the_threshold_when_none_is_given():
    frame = p.encode(p.Write(45.0))
    assert frame[6:8] == b"\xff\xff"
    assert p.decode(frame).current_threshold_a is None


@pytest.mark.parametrize("packet", [p.Write(180.1), p.Write(-1.0), p.Write(float("nan")),
                                    p.Write(90.0, 0.0), p.Write(90.0, 70.0)])
def test_values_the_wire_cannot_carry_are_refused_with_the_unit(packet):
    with pytest.raises(GripperError, match=r" (deg|A) "):
        p.encode(packet)


@given(packets, st.data())
def test_any_single_byte_corruption_is_rejected(packet, data):
    frame = bytearray(p.encode(packet))
    i = data.draw(st.integers(0, len(frame) - 1))
    frame[i] ^= data.draw(st.integers(1, 255))
    with pytest.raises(GripperError):
        p.decode(frame)
    decoder = p.FrameDecoder()
    assert decoder.feed(bytes(frame)) == []          # never a wrong packet from a bad frame


@settings(max_examples=300)
@given(st.binary(max_size=300))
def test_decoder_never_raises_and_accounts_for_every_byte(data):
    decoder = p.FrameDecoder()
    frames = decoder.feed_frames(data[:150]) + decoder.feed_frames(data[150:])
    decoder.reset()
    used = sum(len(payload) + 5 for _, payload in frames)
    assert used + decoder.discarded_bytes == len(data)


# Garbage without the header's first byte cannot start a false frame. With arbitrary garbage a
# false header may pass the 8-bit CRC (1 in 256) and swallow a real frame; see the next test.
garbage = st.binary(max_size=40).map(lambda b: b.replace(b"\xff", b"\x00"))


@given(st.lists(st.tuples(garbage, packets), min_size=1, max_size=8), garbage, st.integers(1, 7))
def test_frames_embedded_in_garbage_are_all_recovered(chunks, tail, piece):
    stream = b"".join(g + p.encode(pk) for g, pk in chunks) + tail
    decoder = p.FrameDecoder()
    out = []
    for i in range(0, len(stream), piece):         # arriving a few bytes at a time
        out += decoder.feed(stream[i:i + piece])
    assert out == [pk for _, pk in chunks]
    assert decoder.discarded_bytes == sum(len(g) for g, _ in chunks) + len(tail)


def test_a_frame_after_a_false_header_is_found_by_rescanning():
    state = p.encode(p.State(10.0, 9.5, 0.1, 0.8, True, False, False, 2.0))
    stream = b"\xff\xfd\x10" + state                # a false header claiming 16 bytes swallows the start
    decoder = p.FrameDecoder()
    assert decoder.feed(stream) == [p.decode(state)]
    assert decoder.bad_checksums == 1 and decoder.discarded_bytes == 3


def test_valid_frames_of_unknown_packets_are_counted_not_returned():
    decoder = p.FrameDecoder()
    assert decoder.feed(p.frame(0x55, b"\x01") + p.frame(p.State.TYPE, b"\x00")) == []
    assert decoder.unknown_frames == 2
