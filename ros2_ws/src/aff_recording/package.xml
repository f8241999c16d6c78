<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aff_recording</name>
  <version>0.1.0</version>
  <description>Recording and analysis: the MCAP recorder node, bag reading and writing, replay, run summaries and the paper-style figures.</description>
  <maintainer email="aff-sitl@example.org">AFF SITL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>aff_common</exec_depend>
  <exec_depend>aff_sim</exec_depend>
  <exec_depend>aff_guidance</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- From PyPI (requirements.lock), in rosdep's naming for pip packages. -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-zstandard-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- The live view (aff-sitl run, docs/live.md): the Foxglove server and scene messages. -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-mcap-ros2-support-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
