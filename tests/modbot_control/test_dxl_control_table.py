"""The MX-64 control tables: the addresses DynamixelHW relies on, EEPROM/RAM split, encodings."""
import pytest

from modbot_control.dxl.control_table import (MX64_P1, MX64_P2, P1_ERRORS, ControlTable, Item, error_names)


@pytest.mark.parametrize("name, address, size", [
    ("model_number", 0, 2), ("firmware_version", 6, 1), ("id", 7, 1), ("baud_rate", 8, 1),
    ("return_delay_time", 9, 1), ("operating_mode", 11, 1), ("current_limit", 38, 2),
    ("velocity_limit", 44, 4), ("max_position_limit", 48, 4), ("min_position_limit", 52, 4),
    ("torque_enable", 64, 1), ("status_return_level", 68, 1), ("hardware_error_status", 70, 1),
    ("velocity_i_gain", 76, 2), ("velocity_p_gain", 78, 2), ("position_d_gain", 80, 2),
    ("position_i_gain", 82, 2), ("position_p_gain", 84, 2), ("goal_current", 102, 2),
    ("goal_velocity", 104, 4), ("goal_position", 116, 4), ("present_current", 126, 2),
    ("present_velocity", 128, 4), ("present_position", 132, 4)])
def test_mx64_2_0_addresses(name, address, size):
    assert (MX64_P2[name].address, MX64_P2[name].size) == (address, size)


@pytest.mark.parametrize("name, address, size", [
    ("model_number", 0, 2), ("id", 3, 1), ("baud_rate", 4, 1), ("return_delay_time", 5, 1),
    ("cw_angle_limit", 6, 2), ("ccw_angle_limit", 8, 2), ("status_return_level", 16, 1),
    ("torque_enable", 24, 1), ("d_gain", 26, 1), ("i_gain", 27, 1), ("p_gain", 28, 1),
    ("goal_position", 30, 2), ("moving_speed", 32, 2), ("present_position", 36, 2),
    ("present_speed", 38, 2), ("present_load", 40, 2), ("current", 68, 2), ("goal_torque", 71, 2)])
def test_mx64_1_0_addresses(name, address, size):
    assert (MX64_P1[name].address, MX64_P1[name].size) == (address, size)


def test_eeprom_and_ram_split():
    assert MX64_P2.is_eeprom(MX64_P2["operating_mode"]) and not MX64_P2.is_eeprom(MX64_P2["torque_enable"])
    # Status Return Level is RAM on 2.0 but EEPROM on 1.0
    assert not MX64_P2.is_eeprom(MX64_P2["status_return_level"])
    assert MX64_P1.is_eeprom(MX64_P1["status_return_level"])


def test_factory_memory_and_model_numbers():
    assert MX64_P1.initial_memory()[0:2] == bytes([0x36, 0x01])        # 310
    m = MX64_P2.initial_memory()
    assert m[0:2] == bytes([0x37, 0x01]) and m[9] == 250 and m[11] == 3 and m[84:86] == (850).to_bytes(2, "little")


def test_state_spans_for_one_read_per_servo():
    assert MX64_P2.span("present_current", "present_position") == (126, 10)
    assert MX64_P1.span("present_position", "present_load") == (36, 6)
    assert MX64_P2.at(86) is None and MX64_P2.at(127).name == "present_current"


def test_signed_items_encode_twos_complement():
    assert MX64_P2["goal_velocity"].encode(-1) == b"\xff\xff\xff\xff"
    assert MX64_P2["present_current"].decode(b"\x9c\xff") == -100


def test_overlapping_items_are_rejected():
    with pytest.raises(ValueError, match="overlaps"):
        ControlTable(0, "bad", 2.0, 10, [Item("a", 0, 2, "R"), Item("b", 1, 1, "R")])


def test_error_bits_are_named():
    # e-Manual Protocol 1.0: error 0x24 = overload and overheating
    assert error_names(0x24, P1_ERRORS) == ["overheating", "overload"]
