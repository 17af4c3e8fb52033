cmake_minimum_required(VERSION 3.20)
project(uvg_ros_msgs)

# Interface package of uvg_ros. Builds with colcon on a full ROS 2 install, and
# with plain cmake against the PyPI ROS 2 wheels (see setup.sh at the repo top).

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GaitEvent.msg"
  "msg/EffortCommand.msg"
  "msg/CotReport.msg"
  "msg/ControllerDiagnostics.msg"
  "msg/SimStatus.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
