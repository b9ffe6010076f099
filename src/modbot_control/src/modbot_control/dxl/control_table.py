"""The control tables of the MX-64 (Protocol 1.0, model 310) and MX-64(2.0) (model 311).

Addresses, sizes, access, initial values and value ranges as the e-Manual lists them
(docs/en/dxl/mx/mx-64.md and mx-64-2.md; hw_style_anchors.md §1.1). An item below
``eeprom_end`` lives in EEPROM; on 2.0 those can only be written with Torque Enable = 0.
Ranges the e-Manual bounds by another register (Goal Velocity by Velocity Limit, …) are checked
by the emulator (a Data Limit Error), not here: those items keep their type's range. Indirect
addresses (2.0) are not listed.

>>> MX64_P2.span("present_current", "present_position")     # one sync read: current+velocity+position
(126, 10)
>>> MX64_P1["goal_position"].address, MX64_P1["goal_position"].size
(30, 2)
"""
from dataclasses import dataclass
from typing import FrozenSet, Optional

MODEL_MX64_P1 = 310
MODEL_MX64_P2 = 311

# Operating Mode (11) values on 2.0 (e-Manual control_table_opmode_six_2)
OPERATING_MODES = {"current": 0, "velocity": 1, "position": 3, "extended_position": 4,
                   "current_based_position": 5, "pwm": 16}

# Hardware Error Status (70) bits on 2.0, and the 1.0 status error bits (e-Manual shutdown page)
P2_HARDWARE_ERRORS = {0: "input voltage", 2: "overheating", 3: "motor encoder", 4: "electrical shock",
                      5: "overload"}
P1_ERRORS = {0: "input voltage", 1: "angle limit", 2: "overheating", 3: "range", 4: "checksum",
             5: "overload", 6: "instruction"}
# 2.0 status packet error numbers (bit 7 is the alert bit)
P2_ERROR_NUMBERS = {1: "result fail", 2: "instruction", 3: "CRC", 4: "data range", 5: "data length",
                    6: "data limit", 7: "access"}
P2_ALERT = 0x80


def error_names(bits, table):
    """Names of the set bits of an error byte: ``error_names(0x24, P1_ERRORS)`` → overheating, overload."""
    return [name for bit, name in sorted(table.items()) if bits & (1 << bit)]


@dataclass(frozen=True)
class Item:
    name: str
    address: int
    size: int
    access: str                       # "R" or "RW"
    initial: Optional[int] = None     # None: set by the device (model data, present values)
    low: Optional[int] = None         # accepted values for a write
    high: Optional[int] = None
    signed: bool = False
    values: Optional[FrozenSet[int]] = None   # the only accepted values, if listed

    @property
    def writable(self):
        return self.access == "RW"

    def encode(self, value):
        """Little-endian bytes of a value (two's complement if the item is signed)."""
        if self.signed:
            value &= (1 << (8 * self.size)) - 1
        return int(value).to_bytes(self.size, "little")

    def decode(self, data):
        return int.from_bytes(bytes(data[:self.size]), "little", signed=self.signed)


class ControlTable:
    def __init__(self, model, name, protocol, eeprom_end, items):
        self.model, self.name, self.protocol, self.eeprom_end = model, name, protocol, eeprom_end
        self.items = {i.name: i for i in items}
        self._by_address = {}
        for item in items:
            for a in range(item.address, item.address + item.size):
                if a in self._by_address:
                    raise ValueError(f"{name}: {item.name} overlaps {self._by_address[a].name} at address {a}")
                self._by_address[a] = item
        self.size = max(i.address + i.size for i in items)

    def __getitem__(self, name):
        return self.items[name]

    def __contains__(self, name):
        return name in self.items

    def at(self, address):
        """The item that holds byte ``address``, or None in a gap."""
        return self._by_address.get(address)

    def span(self, *names):
        """(address, length) of the smallest contiguous block holding all the named items."""
        items = [self.items[n] for n in names]
        start = min(i.address for i in items)
        return start, max(i.address + i.size for i in items) - start

    def is_eeprom(self, item):
        return item.address < self.eeprom_end

    def initial_memory(self):
        memory = bytearray(self.size)
        for item in self.items.values():
            if item.initial is not None:
                memory[item.address:item.address + item.size] = item.encode(item.initial)
        return memory


def _i(name, address, size, access="RW", initial=None, low=None, high=None, signed=False, values=None):
    return Item(name, address, size, access, initial, low, high, signed, frozenset(values) if values else None)


MX64_P1 = ControlTable(MODEL_MX64_P1, "MX-64", 1.0, 24, [
    # EEPROM
    _i("model_number", 0, 2, "R", MODEL_MX64_P1),
    _i("firmware_version", 2, 1, "R"),
    _i("id", 3, 1, initial=1, low=0, high=253),
    _i("baud_rate", 4, 1, initial=34, low=0, high=252),
    _i("return_delay_time", 5, 1, initial=250, low=0, high=254),
    _i("cw_angle_limit", 6, 2, initial=0, low=0, high=4095),
    _i("ccw_angle_limit", 8, 2, initial=4095, low=0, high=4095),
    _i("temperature_limit", 11, 1, initial=80, low=0, high=99),
    _i("min_voltage_limit", 12, 1, initial=60, low=50, high=250),
    _i("max_voltage_limit", 13, 1, initial=240, low=50, high=250),
    _i("max_torque", 14, 2, initial=1023, low=0, high=1023),
    _i("status_return_level", 16, 1, initial=2, low=0, high=2),
    _i("alarm_led", 17, 1, initial=36, low=0, high=127),
    _i("shutdown", 18, 1, initial=36, low=0, high=127),
    _i("multi_turn_offset", 20, 2, initial=0, low=-24576, high=24576, signed=True),
    _i("resolution_divider", 22, 1, initial=1, low=1, high=4),
    # RAM
    _i("torque_enable", 24, 1, initial=0, low=0, high=1),
    _i("led", 25, 1, initial=0, low=0, high=1),
    _i("d_gain", 26, 1, initial=0, low=0, high=254),
    _i("i_gain", 27, 1, initial=0, low=0, high=254),
    _i("p_gain", 28, 1, initial=32, low=0, high=254),
    _i("goal_position", 30, 2, low=-28672, high=28672, signed=True),
    _i("moving_speed", 32, 2, initial=0, low=0, high=2047),
    _i("torque_limit", 34, 2, initial=1023, low=0, high=1023),
    _i("present_position", 36, 2, "R", signed=True),
    _i("present_speed", 38, 2, "R"),
    _i("present_load", 40, 2, "R"),
    _i("present_voltage", 42, 1, "R"),
    _i("present_temperature", 43, 1, "R"),
    _i("registered", 44, 1, "R", 0),
    _i("moving", 46, 1, "R", 0),
    _i("lock", 47, 1, initial=0, low=0, high=1),
    _i("punch", 48, 2, initial=0, low=0, high=1023),
    _i("realtime_tick", 50, 2, "R", 0),
    _i("current", 68, 2, initial=2048, low=0, high=4095),
    _i("torque_ctrl_mode_enable", 70, 1, initial=0, low=0, high=1),
    _i("goal_torque", 71, 2, initial=0, low=0, high=2047),
    _i("goal_acceleration", 73, 1, initial=0, low=0, high=254),
])

MX64_P2 = ControlTable(MODEL_MX64_P2, "MX-64(2.0)", 2.0, 64, [
    # EEPROM
    _i("model_number", 0, 2, "R", MODEL_MX64_P2),
    _i("model_information", 2, 4, "R", 0),
    _i("firmware_version", 6, 1, "R"),
    _i("id", 7, 1, initial=1, low=0, high=252),
    _i("baud_rate", 8, 1, initial=1, low=0, high=7),
    _i("return_delay_time", 9, 1, initial=250, low=0, high=254),
    _i("drive_mode", 10, 1, initial=0, low=0, high=5),
    _i("operating_mode", 11, 1, initial=3, low=0, high=16, values=OPERATING_MODES.values()),
    _i("secondary_id", 12, 1, initial=255, low=0, high=255),
    _i("protocol_version", 13, 1, initial=2, low=1, high=2),
    _i("homing_offset", 20, 4, initial=0, low=-1044479, high=1044479, signed=True),
    _i("moving_threshold", 24, 4, initial=10, low=0, high=1023),
    _i("temperature_limit", 31, 1, initial=80, low=0, high=100),
    _i("max_voltage_limit", 32, 2, initial=160, low=95, high=160),
    _i("min_voltage_limit", 34, 2, initial=95, low=95, high=160),
    _i("pwm_limit", 36, 2, initial=885, low=0, high=885),
    _i("current_limit", 38, 2, initial=1941, low=0, high=1941),
    _i("acceleration_limit", 40, 4, initial=32767, low=0, high=32767),
    _i("velocity_limit", 44, 4, initial=435, low=0, high=1023),
    _i("max_position_limit", 48, 4, initial=4095, low=0, high=4095),
    _i("min_position_limit", 52, 4, initial=0, low=0, high=4095),
    _i("shutdown", 63, 1, initial=52, low=0, high=255),
    # RAM
    _i("torque_enable", 64, 1, initial=0, low=0, high=1),
    _i("led", 65, 1, initial=0, low=0, high=1),
    _i("status_return_level", 68, 1, initial=2, low=0, high=2),
    _i("registered_instruction", 69, 1, "R", 0),
    _i("hardware_error_status", 70, 1, "R", 0),
    _i("velocity_i_gain", 76, 2, initial=1920, low=0, high=16383),
    _i("velocity_p_gain", 78, 2, initial=100, low=0, high=16383),
    _i("position_d_gain", 80, 2, initial=0, low=0, high=16383),
    _i("position_i_gain", 82, 2, initial=0, low=0, high=16383),
    _i("position_p_gain", 84, 2, initial=850, low=0, high=16383),
    _i("feedforward_2nd_gain", 88, 2, initial=0, low=0, high=16383),
    _i("feedforward_1st_gain", 90, 2, initial=0, low=0, high=16383),
    _i("bus_watchdog", 98, 1, initial=0, low=0, high=127),
    _i("goal_pwm", 100, 2, initial=0, low=-32768, high=32767, signed=True),
    _i("goal_current", 102, 2, initial=0, low=-32768, high=32767, signed=True),
    _i("goal_velocity", 104, 4, initial=0, low=-2 ** 31, high=2 ** 31 - 1, signed=True),
    _i("profile_acceleration", 108, 4, initial=0, low=0, high=32767),
    _i("profile_velocity", 112, 4, initial=0, low=0, high=32767),
    _i("goal_position", 116, 4, low=-1048575, high=1048575, signed=True),
    _i("realtime_tick", 120, 2, "R", 0),
    _i("moving", 122, 1, "R", 0),
    _i("moving_status", 123, 1, "R", 0),
    _i("present_pwm", 124, 2, "R", signed=True),
    _i("present_current", 126, 2, "R", signed=True),
    _i("present_velocity", 128, 4, "R", signed=True),
    _i("present_position", 132, 4, "R", signed=True),
    _i("velocity_trajectory", 136, 4, "R", signed=True),
    _i("position_trajectory", 140, 4, "R", signed=True),
    _i("present_input_voltage", 144, 2, "R"),
    _i("present_temperature", 146, 1, "R"),
])

TABLES = {MODEL_MX64_P1: MX64_P1, MODEL_MX64_P2: MX64_P2}
EXPECTED_MODEL = {1.0: MODEL_MX64_P1, 2.0: MODEL_MX64_P2}
