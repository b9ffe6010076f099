# A WRITE to the simulated gripper servo's firmware (modbot_control/GripperServoController).
# The load threshold the controller has until a command sets one, and the gripper server's sim
# driver's default: 31 N with the shipped four-bar's 8.16 mm lever arm.
float64 DEFAULT_THRESHOLD = 0.25
# The servo's range in degrees (0 open - 180 closed; SimHW's gripper_servo joint: 0..pi rad).
float64 MIN_ANGLE_DEG = 0.0
float64 MAX_ANGLE_DEG = 180.0
uint32 seq            # echoed in GripperServoState.command_seq once the control loop has taken it
float64 position      # target servo angle, rad (0 open - pi closed)
float64 threshold     # load threshold, N m; 0 keeps the present one
