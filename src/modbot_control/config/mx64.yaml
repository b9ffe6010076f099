# DYNAMIXEL MX-64(2.0) servo model used by SimHW and by the bus emulator.
# Sources: thesis Table 6.1 (stall torque 6 N·m, 12 V), e-Manual MX-64(2.0) (no-load speed 63 rpm
# at 12 V, gear ratio 200:1, PWM limit 885 = 100 %, current unit 3.36 mA, velocity unit 0.229 rpm,
# position 4096 ticks/rev, controller gain scalings). Values marked "assumed" are ours.
supply_voltage: 12.0          # V
gear_ratio: 200.0
stall_torque: 6.0             # N·m at the output, at supply_voltage
no_load_speed: 6.5973         # rad/s at the output (63 rpm)
stall_current: 4.1            # A at supply_voltage (e-Manual)
rotor_inertia: 7.0e-8         # kg·m² at the motor (assumed: a 12 V coreless motor of this class)
viscous_friction: 0.0         # N·m/(rad/s) at the output beyond the back-EMF (assumed: none)
pwm_limit: 885                # register units, 100 % duty
current_limit: 1941           # register units (× 3.36 mA = 6.52 A)
velocity_limit: 435             # register units (× 0.229 rpm; the e-Manual's initial Velocity Limit)
current_time_constant: 0.001  # s, first-order lag of the internal current loop (assumed)
gains:                        # factory defaults (register values)
  position_p: 850
  position_i: 0
  position_d: 0
  velocity_p: 100
  velocity_i: 1920
