cmake_minimum_required(VERSION 3.0.2)
project(modbot_msgs)

find_package(catkin REQUIRED COMPONENTS
  message_generation
  std_msgs
  trajectory_msgs
  geometry_msgs
)

add_message_files(
  FILES
  MotionGoal.msg
  GripperServoCommand.msg
  GripperServoState.msg
)

add_service_files(
  FILES
  SpawnObject.srv
  RemoveObject.srv
  GetObjectPose.srv
  Plan.srv
  Ptp.srv
  Lin.srv
  Execute.srv
  SceneAdd.srv
  SceneObject.srv
  SceneAttach.srv
  SceneList.srv
)

generate_messages(
  DEPENDENCIES
  std_msgs
  trajectory_msgs
  geometry_msgs
)

catkin_package(
  CATKIN_DEPENDS message_runtime std_msgs trajectory_msgs geometry_msgs
)
