cmake_minimum_required(VERSION 3.21)  # 3.21: the IMPORTED_TARGETS directory property
project(tf2_msgs)

# ROS 2's tf2_msgs/TFMessage (the /tf message), for the PyPI ROS 2 wheels, which have no
# tf2_msgs: its message definition, as ros2/geometry2's tf2_msgs has it, built with plain
# cmake by setup.sh. A full ROS 2 install has the real package; colcon does not look in
# here (msg_defs/ is the package uvg_ros_msgs).

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

include("${CMAKE_CURRENT_LIST_DIR}/../cmake/python_include_dirs.cmake")
uvg_replace_missing_python_include_dirs()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
