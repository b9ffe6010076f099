"""The DYNAMIXEL MX-64 bus (thesis §5.3, §6.3, §7.1.6): ``units`` (every register ↔ SI
conversion), ``control_table`` (MX-64 and MX-64(2.0)), ``protocol`` (1.0 checksum, 2.0 CRC-16 and
byte stuffing), ``emulator`` (a servo chain on a pty, byte-exact for the real SDK), ``bus`` (the
SDK-facing reads and writes), ``hw`` (``DynamixelHW``, the RobotHW) and ``tuning`` (step tests).

``units``, ``control_table``, ``protocol`` and ``tuning``'s metrics are pure; ``emulator`` needs
only the servo model; ``bus`` and ``hw`` drive the official ``dynamixel_sdk`` over pyserial.
"""
