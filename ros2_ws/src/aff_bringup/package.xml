<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aff_bringup</name>
  <version>0.1.0</version>
  <description>What starts and drives a run: the graph table, run configuration, orchestrator, demo, resim, the in-process loop and the aff-sitl command.</description>
  <maintainer email="aff-sitl@example.org">AFF SITL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>aff_common</exec_depend>
  <exec_depend>aff_sim</exec_depend>
  <exec_depend>aff_sensors</exec_depend>
  <exec_depend>aff_guidance</exec_depend>
  <exec_depend>aff_autopilot</exec_depend>
  <exec_depend>aff_recording</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <!-- The container (aff_bringup.container) imports the node modules by name and runs
       them in its own process, with every message package they use. -->
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- aff-sitl campaign (aff_bringup.campaign): Dask runs the tasks, pyarrow the table,
       matplotlib the report's plots. -->
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-dask-pip</exec_depend>
  <exec_depend>python3-distributed-pip</exec_depend>
  <exec_depend>python3-pyarrow-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
