cmake_minimum_required(VERSION 3.8)
project(cdpc_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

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
  DEPENDENCIES action_msgs geometry_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
