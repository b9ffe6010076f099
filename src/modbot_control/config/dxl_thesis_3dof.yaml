# The thesis' 3-DOF arm (thesis_3dof) on MX-64(2.0) servos, Protocol 2.0, through a U2D2 /
# USB2Dynamixel (thesis §6.3). Velocity-based trajectory control with the inner velocity loop
# tuned in §7.1.6 (P = 20, I = 3); position for holding, current (the effort interface) for the
# computed torque controller (§8: torque → Goal Current through K_t = 6 N·m / 4.1 A).
# Without a robot: `modbot dxl emulate --ids 1-3 --return-delay-us 0 --link /tmp/modbot_dxl`
# and port: /tmp/modbot_dxl (controller_manager _hardware_options:="{config: THIS, port: /tmp/modbot_dxl}").
port: /dev/ttyUSB0
baud: 1000000
protocol: 2.0
latency_timer: 0.001       # s: set the FTDI latency timer to 1 ms (udev rule or sysfs); the SDK assumes 16 ms
retries: 2                 # per cycle, within half the control period
silence_timeout: 0.1       # s without a reply before a servo is a fault
return_delay_time: 0.0     # s; the factory 500 µs would cost 3 ms per 6-servo read
switch_velocity: 0.05      # rad/s: mode changes only below this speed
on_shutdown: hold          # or torque_off
joints:
  - {name: joint1, id: 1, mode: velocity, modes: [velocity, position, current], zero_offset: 0.0, direction: 1,
     gains: {velocity_p: 20, velocity_i: 3}}
  - {name: joint2, id: 2, mode: velocity, modes: [velocity, position, current], zero_offset: 0.0, direction: 1,
     gains: {velocity_p: 20, velocity_i: 3}}
  - {name: joint3, id: 3, mode: velocity, modes: [velocity, position, current], zero_offset: 0.0, direction: 1,
     gains: {velocity_p: 20, velocity_i: 3}}
