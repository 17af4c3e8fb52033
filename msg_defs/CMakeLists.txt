cmake_minimum_required(VERSION 3.21)  # 3.21: the IMPORTED_TARGETS directory property
project(uvg_ros_msgs)

# Interface package of uvg_ros. Builds with colcon on a full ROS 2 install, and
# with plain cmake against the PyPI ROS 2 wheels (see setup.sh at the repo top).

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GaitEvent.msg"
  "msg/EffortCommand.msg"
  "msg/CotReport.msg"
  "msg/ControllerDiagnostics.msg"
  "msg/SimStatus.msg"
  "msg/BipedState.msg"
  "msg/BipedStateBatch.msg"
  "msg/WalkCommand.msg"
  "msg/ModeChange.msg"
  "msg/FootContacts.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

# The wheels' Python include dirs (cmake/python_include_dirs.cmake says why).
include("${CMAKE_CURRENT_LIST_DIR}/cmake/python_include_dirs.cmake")

# After rosidl_generate_interfaces, which may find_package() further dependencies; the
# check that rejects missing dirs runs later, when CMake generates the build system.
uvg_replace_missing_python_include_dirs()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
