<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uvg_ros</name>
  <version>0.1.0</version>
  <description>Underactuated Virtual Gravity (UVG) control of a planar kneed biped, benchmarked against TOPT + NMPC.</description>
  <maintainer email="uvg_ros@example.org">uvg_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Exactly what uvg_ros/ imports; test/test_dependencies.py compares the two. -->

  <!-- setup.py is a setuptools script (ament_python). -->
  <buildtool_depend>python3-setuptools</buildtool_depend>

  <!-- ROS 2 packages. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>uvg_ros_msgs</exec_depend>

  <!-- Python packages, by rosdep key. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rich</exec_depend>
  <!-- sweeps and the design search on Dask (dask.distributed); Debian's package name -->
  <exec_depend>python3-distributed</exec_depend>
  <!-- CasADi is not packaged for the ROS platforms in a usable form (Ubuntu's
       python3-casadi is built against NumPy 1); casadi-pip is rosdep's key for PyPI's. -->
  <exec_depend>casadi-pip</exec_depend>
  <!-- mcap-ros2-support is rosdep's key for that PyPI package; it also brings in mcap
       (its PyPI dependency), which uvg_ros imports too and which has no rosdep key of
       its own. -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- foxglove-sdk (the live view of uvg-ros run) has no rosdep key in rosdistro's
       rosdep/python.yaml. This key follows rosdep's "-pip" naming: resolve it with a local
       rosdep source (python3-foxglove-sdk-pip: {ubuntu: {pip: {packages: [foxglove-sdk]}}}),
       or skip it with rosdep install's skip-keys option and pip install foxglove-sdk. -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <!-- Only the tests (test/) import these. -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
