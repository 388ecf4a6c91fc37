cmake_minimum_required(VERSION 3.8)
project(cdpc_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/BridgeState.msg"
  "msg/MotionStatus.msg"
  "srv/DistributeTensions.srv"
  "srv/ComputeInclination.srv"
  "srv/ComputeWorkspace.srv"
  "srv/MoveTo.srv"
  "srv/PickAndPlace.srv"
  "action/MoveTo.action"
  "action/PickAndPlace.action"
  "action/PlayTrajectory.action"
  DEPENDENCIES action_msgs builtin_interfaces geometry_msgs std_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
