# The thesis' 3-DOF arm as built (§6.3, §7.1.6): MX-64T servos on Protocol 1.0 (model 310).
# Joint mode (position, P/I/D Gain registers; factory P = 32) and wheel mode (velocity, Moving
# Speed in 0.114 rpm units); Protocol 1.0 has no current control, hence no effort interface.
# Without a robot: `modbot dxl emulate --protocol 1.0 --ids 1-3 --return-delay-us 0 --link /tmp/modbot_dxl`.
port: /dev/ttyUSB0
baud: 1000000
protocol: 1.0
latency_timer: 0.001
return_delay_time: 0.0
on_shutdown: hold
joints:
  - {name: joint1, id: 1, mode: velocity, modes: [velocity, position]}
  - {name: joint2, id: 2, mode: velocity, modes: [velocity, position]}
  - {name: joint3, id: 3, mode: velocity, modes: [velocity, position]}
