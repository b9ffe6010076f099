"""The emulated MX-64 chain, driven by the real dynamixel_sdk (PortHandler, PacketHandler, group
reads and writes) over its pty, exactly as a user's program would drive real servos."""
import os
import termios
import time

import dynamixel_sdk as sdk
import pytest
import serial
from hypothesis import given, settings, strategies as st

from modbot_control.dxl import protocol as p
from modbot_control.dxl import units as u
from modbot_control.dxl.control_table import MX64_P1, MX64_P2
from modbot_control.dxl.emulator import Emulator, main, parse_ids, reply_times
from modbot_control.errors import ControlError
from modbot_control.servo_model import MX64Params

P2_OK, P2_ALERT = 0, 0x80
ACCESS, RANGE, LIMIT, LENGTH = 7, 4, 6, 5


pytestmark = pytest.mark.usefixtures("shared_machine")   # tests/modbot_control/conftest.py


@pytest.fixture
def make():
    """Emulator factory; each emulator and SDK port it opened is closed after the test."""
    opened = []

    def factory(ids=(1, 2, 3), protocol=2.0, **kwargs):
        em = Emulator(ids, protocol, **kwargs)
        port = sdk.PortHandler(em.port)
        assert port.openPort()
        opened.append((em, port))
        return em, port, sdk.PacketHandler(protocol)

    yield factory
    for em, port in opened:
        try:
            port.closePort()
        except (OSError, serial.SerialException, termios.error):
            pass
        em.close()


def wait_until(condition, timeout=3.0):
    """Poll a physical condition of the emulated servo (its own clock follows the wall clock)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


# --- identity, framing, ordering -----------------------------------------------------------
@pytest.mark.parametrize("protocol, model", [(1.0, 310), (2.0, 311)])
def test_ping_finds_each_servo_and_nothing_else(make, protocol, model):
    em, port, ph = make((1, 2, 5), protocol)
    for dxl_id in (1, 2, 5):
        assert ph.ping(port, dxl_id) == (model, sdk.COMM_SUCCESS, 0)
    assert ph.ping(port, 3)[1] == sdk.COMM_RX_TIMEOUT
    table = MX64_P1 if protocol == 1.0 else MX64_P2
    firmware, result, _ = ph.read1ByteTxRx(port, 5, table["firmware_version"].address)
    assert result == sdk.COMM_SUCCESS and firmware > 0


def test_p1_manual_ping_is_answered_byte_for_byte_without_echo(make):
    em, port, _ = make((1,), 1.0)
    port.ser.write(bytes.fromhex("ff ff 01 02 01 fb"))         # e-Manual Protocol 1.0 ping example
    reply = b""
    deadline = time.monotonic() + 30.0                        # a hang detector
    while len(reply) < 6 and time.monotonic() < deadline:
        reply += port.ser.read(64)
    time.sleep(0.02)
    reply += port.ser.read(64)
    assert reply == bytes.fromhex("ff ff 01 02 00 fc")          # the status only: no echo


def test_p2_broadcast_ping_lists_the_chain(make):
    em, port, ph = make((4, 1, 2), 2.0)
    found, result = ph.broadcastPing(port)
    assert result == sdk.COMM_SUCCESS
    assert found == {1: [311, 44], 2: [311, 44], 4: [311, 44]}


def test_sync_read_answers_in_the_request_order(make):
    """GroupSyncRead discards a status packet from an unexpected ID, so reading in the order
    3, 1, 2 succeeds only if the chain answers in that order, as the real one does."""
    em, port, ph = make((1, 2, 3), 2.0, positions=(0.1, -0.2, 0.3))
    reader = sdk.GroupSyncRead(port, ph, 126, 10)
    for dxl_id in (3, 1, 2):
        reader.addParam(dxl_id)
    assert reader.txRxPacket() == sdk.COMM_SUCCESS
    for dxl_id, q in ((1, 0.1), (2, -0.2), (3, 0.3)):
        ticks = u.to_signed(reader.getData(dxl_id, 132, 4), 4)
        assert u.ticks_to_rad(ticks) == pytest.approx(q, abs=u.RAD_PER_TICK)


def test_p2_group_bulk_read_mixes_addresses(make):
    em, port, ph = make((1, 2), 2.0)
    reader = sdk.GroupBulkRead(port, ph)
    reader.addParam(2, 11, 1)          # Operating Mode
    reader.addParam(1, 0, 2)           # Model Number
    assert reader.txRxPacket() == sdk.COMM_SUCCESS
    assert reader.getData(2, 11, 1) == 3 and reader.getData(1, 0, 2) == 311


def test_p1_group_bulk_read_is_broken_in_the_pinned_sdk_but_bulk_read_works(make):
    em, port, ph = make((1, 2), 1.0, positions=(0.5, -0.5))
    reader = sdk.GroupBulkRead(port, ph)
    reader.addParam(1, 36, 2)
    with pytest.raises(TypeError):
        reader.txPacket()              # dynamixel-sdk 3.8.2-4.1.0: bulkReadTx() arity
    port.is_using = False
    # the same instruction through the packet handler's own bulkReadTx is answered in order
    param = [2, 1, 36, 2, 2, 36]       # (length, id, address) per servo
    assert ph.bulkReadTx(port, param, len(param)) == sdk.COMM_SUCCESS
    for dxl_id, q in ((1, 0.5), (2, -0.5)):
        data, result, error = ph.readRx(port, dxl_id, 2)
        assert (result, error) == (sdk.COMM_SUCCESS, 0)
        assert u.ticks_to_rad(data[0] | data[1] << 8) == pytest.approx(q, abs=u.RAD_PER_TICK)


def test_p1_bulk_read_stops_at_a_silent_servo(make):
    """e-Manual: in a 1.0 BULK_READ each servo answers after the preceding one's status."""
    em, port, ph = make((1, 2, 3), 1.0)
    em.unplug_servo(2)
    param = [2, 1, 36, 2, 2, 36, 2, 3, 36]
    assert ph.bulkReadTx(port, param, len(param)) == sdk.COMM_SUCCESS
    assert ph.readRx(port, 1, 2)[1] == sdk.COMM_SUCCESS
    assert ph.readRx(port, 3, 2)[1] == sdk.COMM_RX_TIMEOUT          # waits for ID 2 in vain


def test_p1_group_sync_read_is_not_available(make):
    em, port, ph = make((1,), 1.0)
    reader = sdk.GroupSyncRead(port, ph, 36, 6)
    assert not reader.addParam(1)
    assert reader.txRxPacket() == sdk.COMM_NOT_AVAILABLE


@pytest.fixture(scope="module")
def servo7():
    """One servo (ID 7) per protocol, with an SDK port on each."""
    chains = {}
    for protocol in (1.0, 2.0):
        em = Emulator((7,), protocol)
        port = sdk.PortHandler(em.port)
        assert port.openPort()
        chains[protocol] = em, port, sdk.PacketHandler(protocol)
    yield chains
    for em, port, _ in chains.values():
        port.closePort()
        em.close()


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_any_read_the_sdk_builds_is_answered_with_the_control_table(servo7, data):
    protocol = data.draw(st.sampled_from([1.0, 2.0]))
    table = MX64_P1 if protocol == 1.0 else MX64_P2
    em, port, ph = servo7[protocol]
    address = data.draw(st.integers(0, table.eeprom_end - 1))
    length = data.draw(st.integers(1, table.eeprom_end - address))
    got, result, error = ph.readTxRx(port, 7, address, length)
    assert (result, error) == (sdk.COMM_SUCCESS, 0)
    expected = table.initial_memory()
    for name in ("id", "firmware_version", "baud_rate", "return_delay_time"):
        expected[table[name].address] = em.register(7, name)
    assert bytes(got) == bytes(expected[address:address + length])


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_any_sync_write_the_sdk_builds_reaches_its_servos(servo7, data):
    protocol = data.draw(st.sampled_from([1.0, 2.0]))
    em, port, ph = servo7[protocol]
    led = (MX64_P1 if protocol == 1.0 else MX64_P2)["led"].address
    others = data.draw(st.lists(st.integers(0, 252).filter(lambda i: i != 7), max_size=6, unique=True))
    value = data.draw(st.integers(0, 1))
    writer = sdk.GroupSyncWrite(port, ph, led, 1)
    for dxl_id in others + [7]:
        writer.addParam(dxl_id, [value])
    assert writer.txPacket() == sdk.COMM_SUCCESS
    assert ph.read1ByteTxRx(port, 7, led) == (value, sdk.COMM_SUCCESS, 0)


# --- writes, rules and errors ----------------------------------------------------------------
def test_sync_write_moves_each_servo_in_velocity_mode(make):
    em, port, ph = make((1, 2), 2.0, return_delay=0.0)
    for dxl_id in (1, 2):
        assert ph.write1ByteTxRx(port, dxl_id, 11, 1) == (sdk.COMM_SUCCESS, 0)   # velocity mode
        assert ph.write1ByteTxRx(port, dxl_id, 64, 1) == (sdk.COMM_SUCCESS, 0)
    writer = sdk.GroupSyncWrite(port, ph, 104, 4)
    writer.addParam(1, list(MX64_P2["goal_velocity"].encode(100)))               # 2.40 rad/s
    writer.addParam(2, list(MX64_P2["goal_velocity"].encode(-50)))
    assert writer.txPacket() == sdk.COMM_SUCCESS
    assert wait_until(lambda: abs(em.state(1)["velocity"] - 100 * u.P2_VELOCITY_UNIT) < 0.1
                      and abs(em.state(2)["velocity"] + 50 * u.P2_VELOCITY_UNIT) < 0.1)
    raw, result, _ = ph.read4ByteTxRx(port, 2, 128)
    assert result == sdk.COMM_SUCCESS and u.to_signed(raw, 4) == pytest.approx(-50, abs=3)


def test_eeprom_is_locked_while_torque_is_on_on_2_0(make):
    em, port, ph = make((1,), 2.0)
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, P2_OK)
    assert ph.write1ByteTxRx(port, 1, 11, 1) == (sdk.COMM_SUCCESS, ACCESS)       # Operating Mode
    assert em.register(1, "operating_mode") == 3
    assert ph.write1ByteTxRx(port, 1, 64, 0) == (sdk.COMM_SUCCESS, P2_OK)
    assert ph.write1ByteTxRx(port, 1, 11, 1) == (sdk.COMM_SUCCESS, P2_OK)
    assert em.register(1, "operating_mode") == 1


def test_p1_eeprom_follows_the_lock_register(make):
    em, port, ph = make((1,), 1.0)
    assert ph.write1ByteTxRx(port, 1, 24, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 5, 0) == (sdk.COMM_SUCCESS, 0)             # torque on: allowed on 1.0
    assert ph.write1ByteTxRx(port, 1, 47, 1) == (sdk.COMM_SUCCESS, 0)            # Lock
    assert ph.write1ByteTxRx(port, 1, 5, 10) == (sdk.COMM_SUCCESS, 0x08)         # range error bit
    assert em.register(1, "return_delay_time") == 0


@pytest.mark.parametrize("address, data, error", [
    (11, [2], RANGE),                                   # Operating Mode 2 does not exist
    (104, list(MX64_P2["goal_velocity"].encode(436)), LIMIT),     # above Velocity Limit 435
    (102, list(MX64_P2["goal_current"].encode(-1942)), LIMIT),    # beyond Current Limit 1941
    (116, list(MX64_P2["goal_position"].encode(5000)), LIMIT),    # beyond Max Position Limit 4095
    (132, [0, 0, 0, 0], ACCESS),                        # Present Position is read-only
    (86, [1, 2], ACCESS),                               # a gap of the table
    (116, [0, 8], LENGTH),                              # half of the 4-byte Goal Position
])
def test_p2_write_errors(make, address, data, error):
    em, port, ph = make((1,), 2.0)
    before = em.register(1, "goal_position")
    assert ph.writeTxRx(port, 1, address, len(data), data) == (sdk.COMM_SUCCESS, error)
    assert em.register(1, "goal_position") == before


def test_p1_goal_outside_the_angle_limits_sets_the_angle_error(make):
    em, port, ph = make((1,), 1.0)
    assert ph.write2ByteTxRx(port, 1, 8, 3000) == (sdk.COMM_SUCCESS, 0)          # CCW Angle Limit
    assert ph.write2ByteTxRx(port, 1, 30, 3500) == (sdk.COMM_SUCCESS, 0x02)
    assert ph.write2ByteTxRx(port, 1, 30, 2500) == (sdk.COMM_SUCCESS, 0)


def test_broadcast_write_changes_all_and_answers_nothing(make):
    em, port, ph = make((1, 2), 2.0)
    assert ph.write1ByteTxRx(port, p.BROADCAST_ID, 65, 1)[0] == sdk.COMM_SUCCESS   # LED
    assert em.register(1, "led") == em.register(2, "led") == 1
    assert em.stats["replies"] == 0


def test_status_return_level(make):
    em, port, ph = make((1,), 2.0)
    assert ph.write1ByteTxRx(port, 1, 68, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 65, 1)[0] == sdk.COMM_RX_TIMEOUT           # WRITE: no status…
    assert em.register(1, "led") == 1                                          # …but done
    assert ph.read1ByteTxRx(port, 1, 65) == (1, sdk.COMM_SUCCESS, 0)           # READ still answered
    ph.write1ByteTxOnly(port, 1, 68, 0)
    assert ph.read1ByteTxRx(port, 1, 65)[1] == sdk.COMM_RX_TIMEOUT
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS                             # PING always


def test_reg_write_waits_for_action(make):
    em, port, ph = make((1, 2), 2.0)
    assert ph.regWriteTxRx(port, 1, 65, 1, [1]) == (sdk.COMM_SUCCESS, 0)
    assert em.register(1, "led") == 0 and em.register(1, "registered_instruction") == 1
    assert ph.action(port, p.BROADCAST_ID) == sdk.COMM_SUCCESS
    assert wait_until(lambda: em.register(1, "led") == 1)
    assert ph.action(port, 2) == sdk.COMM_SUCCESS and ph.action(port, 1) == sdk.COMM_SUCCESS


def test_factory_reset_keeps_id_and_baud_with_option_2(make):
    em, port, ph = make((5,), 2.0, return_delay=0.0)
    assert ph.factoryReset(port, 5, 0x02) == (sdk.COMM_SUCCESS, 0)
    assert ph.ping(port, 5)[1] == sdk.COMM_SUCCESS
    assert em.register(5, "return_delay_time") == 250


def test_baud_rate_mismatch_is_silence(make):
    em, port, ph = make((1,), 2.0, baud=1_000_000)
    assert port.setBaudRate(57600)
    assert ph.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT
    assert port.setBaudRate(1_000_000)
    assert ph.write1ByteTxRx(port, 1, 8, 1) == (sdk.COMM_SUCCESS, 0)            # Baud Rate → 57600
    assert ph.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT
    assert port.setBaudRate(57600) and ph.ping(port, 1)[1] == sdk.COMM_SUCCESS


def test_a_protocol_1_0_servo_is_deaf_to_2_0(make):
    em, port, ph = make((1, 2), 2.0, models=(311, 310))
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
    assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT


def test_an_mx64_2_0_set_to_protocol_1_0_reports_its_model(make):
    em, port, ph = make((1,), 1.0, models=(311,))
    assert ph.ping(port, 1) == (311, sdk.COMM_SUCCESS, 0)


# --- physics ------------------------------------------------------------------------------
def test_position_mode_reaches_the_goal(make):
    em, port, ph = make((1,), 2.0)
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, 116, u.rad_to_ticks(1.0)) == (sdk.COMM_SUCCESS, 0)
    assert wait_until(lambda: abs(em.state(1)["position"] - 1.0) < 0.01 and abs(em.state(1)["velocity"]) < 0.05)
    raw, _, _ = ph.read4ByteTxRx(port, 1, 132)
    assert u.ticks_to_rad(u.to_signed(raw, 4)) == pytest.approx(1.0, abs=0.01)


def test_current_mode_torque_is_the_torque_constant_times_the_current(make):
    em, port, ph = make((1,), 2.0, load_inertia=0.05)
    kt = MX64Params.load().torque_constant
    assert ph.write1ByteTxRx(port, 1, 11, 0) == (sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    goal = u.amp_to_p2_current(0.3 / kt)                      # 0.3 N·m
    assert ph.write2ByteTxRx(port, 1, 102, goal) == (sdk.COMM_SUCCESS, 0)
    assert wait_until(lambda: em.state(1)["velocity"] > 0.2)
    s = em.state(1)
    assert s["torque"] == pytest.approx(kt * s["current"])
    raw, _, _ = ph.read2ByteTxRx(port, 1, 126)
    assert u.p2_current_to_amp(u.to_signed(raw, 2)) * kt == pytest.approx(0.3, abs=0.02)


def test_p1_wheel_mode_turns_at_moving_speed(make):
    em, port, ph = make((1,), 1.0)
    assert ph.write4ByteTxRx(port, 1, 6, 0) == (sdk.COMM_SUCCESS, 0)              # CW = CCW = 0: wheel
    assert ph.write1ByteTxRx(port, 1, 24, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 1, 32, 1024 + 200) == (sdk.COMM_SUCCESS, 0)    # 200 units CW
    assert wait_until(lambda: abs(em.state(1)["velocity"] + 200 * u.P1_SPEED_UNIT) < 0.1)
    raw, _, _ = ph.read2ByteTxRx(port, 1, 38)
    assert u.p1_speed_to_rad_s(raw) == pytest.approx(-200 * u.P1_SPEED_UNIT, abs=0.1)


# --- fault injection ----------------------------------------------------------------------
def test_dropped_and_corrupted_replies(make):
    em, port, ph = make((1, 2), 2.0)
    em.drop_replies(1, dxl_id=2)
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
    assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
    assert ph.ping(port, 2)[1] == sdk.COMM_SUCCESS
    em.corrupt_replies(1)
    assert ph.ping(port, 1)[1] == sdk.COMM_RX_CORRUPT
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
    assert em.stats["dropped"] == 1 and em.stats["corrupted"] == 1


def test_p2_overload_latches_the_alert_and_cuts_torque(make):
    em, port, ph = make((1,), 2.0)
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    em.set_fault(1, "overload")
    model, result, error = ph.ping(port, 1)
    assert result == sdk.COMM_SUCCESS and error & P2_ALERT
    assert ph.read1ByteTxRx(port, 1, 70) == (0x20, sdk.COMM_SUCCESS, P2_ALERT)    # overload bit 5
    assert not em.state(1)["torque_enabled"]
    ph.write1ByteTxRx(port, 1, 64, 1)
    assert not em.state(1)["torque_enabled"]                                  # only REBOOT resets
    em.set_fault(1, "overload", active=False)
    assert ph.read1ByteTxRx(port, 1, 70)[0] == 0x20                           # still latched
    assert ph.reboot(port, 1)[0] == sdk.COMM_SUCCESS
    assert ph.read1ByteTxRx(port, 1, 70) == (0, sdk.COMM_SUCCESS, 0)


def test_p1_overheating_sets_the_error_bit_in_every_status(make):
    em, port, ph = make((1,), 1.0)
    assert ph.write1ByteTxRx(port, 1, 24, 1) == (sdk.COMM_SUCCESS, 0)
    em.set_fault(1, "overheating")
    assert ph.read1ByteTxRx(port, 1, 43)[2] == 0x04
    assert not em.state(1)["torque_enabled"]                                  # Shutdown 36 selects it
    with pytest.raises(ControlError, match="unknown hardware error"):
        em.set_fault(1, "motor encoder")                                     # a 2.0-only error


def test_unplugged_servo_is_silent_and_powers_up_with_factory_ram(make):
    em, port, ph = make((1, 2), 2.0, return_delay=0.0)
    assert ph.write1ByteTxRx(port, 2, 64, 1) == (sdk.COMM_SUCCESS, 0)
    em.unplug_servo(2)
    assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
    em.plug_servo(2)
    assert ph.ping(port, 2)[1] == sdk.COMM_SUCCESS
    assert ph.read1ByteTxRx(port, 2, 64)[0] == 0                               # RAM: torque off
    assert ph.read1ByteTxRx(port, 2, 9)[0] == 0                                # EEPROM kept


def test_unplugging_the_bus_breaks_the_port_and_replug_brings_it_back(make, tmp_path):
    link = str(tmp_path / "ttyDXL")
    em, port, ph = make((1,), 2.0, link=link)
    assert os.path.realpath(link) == em.port
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    em.unplug()
    assert not os.path.exists(link)
    with pytest.raises((OSError, serial.SerialException, termios.error)):
        ph.ping(port, 1)
    port.is_using = False
    new = em.replug()
    assert os.path.realpath(link) == new
    again = sdk.PortHandler(link)
    assert again.openPort()
    try:
        assert ph.ping(again, 1)[1] == sdk.COMM_SUCCESS
        assert ph.read1ByteTxRx(again, 1, 64)[0] == 1                           # the servo kept its torque
    finally:
        again.closePort()


# --- timing model, CLI --------------------------------------------------------------------
def test_reply_times_follow_wire_time_and_return_delay():
    # sync read of 6 servos, 10 bytes each, at 1 Mbps: 20-byte instruction, 21-byte status packets
    times = reply_times(0.0, 20, 1_000_000, [(0.0, 21, 1_000_000)] * 6)
    assert times[-1] == pytest.approx((20 + 6 * 21) * 10e-6)
    factory = reply_times(0.0, 20, 1_000_000, [(500e-6, 21, 1_000_000)] * 6)
    assert factory[-1] - times[-1] == pytest.approx(3e-3)                      # 0.5 ms per servo


def test_parse_ids():
    assert parse_ids("1-3,7") == [1, 2, 3, 7] and parse_ids("[1, 2]") == [1, 2]
    with pytest.raises(ValueError):
        parse_ids("one")


def test_main_rejects_bad_arguments(capsys):
    assert main(["--ids", "1,1"]) == 2
    assert "distinct" in capsys.readouterr().err
    assert main(["--baud", "123"]) == 2


def test_fault_commands(make):
    em, port, ph = make((1, 2), 2.0)
    assert em.command("drop 1 2") == "drop the next 1 replies of ID 2"
    assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
    assert em.command("fault 1 overload") == "raised overload on ID 1"
    assert ph.ping(port, 1)[2] & P2_ALERT
    assert em.command("unplug 2") == "unplugged ID 2" and not em.state(2)["powered"]
    assert em.command("plug 2") == "plugged ID 2" and em.state(2)["powered"]
    with pytest.raises(ControlError, match="cannot do 'explode 3'; fault commands: drop N"):
        em.command("explode 3")
    with pytest.raises(ControlError, match="unknown hardware error 'melted'"):
        em.command("fault 1 melted")
