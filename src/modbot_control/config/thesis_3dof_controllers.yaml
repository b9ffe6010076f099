# Controllers for thesis_3dof (the layout of ros_control's controllers.yaml; load with the
# controller manager's ~controllers parameter or rosparam load, start with the spawner).
joint_state_controller:
  type: modbot_control/JointStateController
  publish_rate: 50
  # On the servo bus the gripper's finger joints come from the gripper server; in simulation they
  # are SimHW's own joints and this source adds nothing.
  source_list: [/gripper/joint_states]

# Position interface: the servos' own position loops follow the interpolated trajectory. With the
# MX-64's factory position gains (P only) joint 2 sags about 1.6° under the arm's weight, hence
# the goal tolerance; give the servos a Position I gain, or use the velocity or computed torque
# controller below, for accuracy.
arm_controller:
  type: position_controllers/JointTrajectoryController
  joints: [joint1, joint2, joint3]
  constraints:
    goal_time: 0.5
    stopped_velocity_tolerance: 0.05
    joint1: {trajectory: 0.2, goal: 0.05}
    joint2: {trajectory: 0.2, goal: 0.05}
    joint3: {trajectory: 0.2, goal: 0.05}

# Velocity interface (thesis §7.1.6, Figs. 5.6/5.7): PD outer loop with velocity feed-forward
# around the MX-64's velocity PI loop; the outer gains are the thesis' tuned Kp = 5, Kd = 1.
arm_velocity_controller:
  type: velocity_controllers/JointTrajectoryController
  joints: [joint1, joint2, joint3]
  gains:
    joint1: {p: 5.0, d: 1.0}
    joint2: {p: 5.0, d: 1.0}
    joint3: {p: 5.0, d: 1.0}
  constraints:
    goal_time: 0.5
    stopped_velocity_tolerance: 0.05

# Computed torque (thesis §5.2.5): critically damped error dynamics, omega_n in rad/s.
computed_torque_controller:
  type: modbot_control/ComputedTorqueJointTrajectoryController
  joints: [joint1, joint2, joint3]
  omega_n: 30.0
  zeta: 1.0
  # goals stamped "now" start on the 20 ms grid of gripper_controller's frames (its sample_rate),
  # so that the simulated cell repeats whatever the delivery latency (`modbot demo`, issue 18)
  start_grid: 0.02
  constraints:
    goal_time: 0.5
    stopped_velocity_tolerance: 0.05

# The simulated gripper's servo (SimHW's gripper_servo, 0..pi rad = the servo's 0..180 deg) with
# the gripper firmware 1.1's rules (set-point ramp, load stop, hold) in the control loop, on
# simulated time. The gripper server's sim driver sends its WRITEs to /gripper_controller/command
# and reads /gripper_controller/state: rosrun modbot_gripper gripper_server _driver:=sim
gripper_controller:
  type: modbot_control/GripperServoController
  joints: [gripper_servo]
  slew_rate: 300.0          # deg/s, the firmware's
  stall_samples: 2          # samples above the threshold in a row that stop a motion
  sample_rate: 50           # Hz of simulated time: one load sample and hold decision per 20 ms servo frame
  settle_angle: 1.0         # deg
