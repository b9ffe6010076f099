# A WRITE to the simulated gripper servo's firmware (modbot_control/GripperServoController).
uint32 seq            # echoed in GripperServoState.command_seq once the control loop has taken it
float64 position      # target servo angle, rad (0 open - pi closed)
float64 threshold     # load threshold, N m; 0 keeps the present one
