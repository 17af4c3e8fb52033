<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uvg_ros_msgs</name>
  <version>0.1.0</version>
  <description>Messages of the uvg_ros biped stack: gait events, effort commands, cost-of-transport reports, controller diagnostics and simulator status.</description>
  <maintainer email="uvg_ros@example.org">uvg_ros developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <!-- The packages whose types the .msg files use: std_msgs (Header) and
       builtin_interfaces (Time: BipedState.effort_stamp). test/test_dependencies.py
       checks this list against the .msg files. -->
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
