# The simulated gripper servo's firmware state (modbot_control/GripperServoController), as sampled
# by the control loop.
Header header         # stamp: the simulated time of the sample
uint32 command_seq    # seq of the last GripperServoCommand the loop has taken (0: none yet)
float64 target        # rad: the commanded angle (the set-point once a stop has settled)
float64 setpoint      # rad: the angle written to the servo now
float64 position      # rad: the measured servo angle
float64 load          # N m: |effort| of the servo
float64 threshold     # N m
bool stalled          # a load stop has settled (firmware 1.1's STALLED)
bool at_target        # set-point at the target and the fingers within the settle angle of it
