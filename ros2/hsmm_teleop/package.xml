<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hsmm_teleop</name>
  <version>0.1.0</version>
  <description>Semi-autonomous teleoperation that learns an HSMM online: operator_node, remote_node and the hsmm tool (Rust, built with cargo), the launch file and the parameter files.</description>
  <maintainer email="maintainers@example.org">hsmm-teleop maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <!-- The nodes speak these types over DDS (they do not link to them); a user's
       ros2 topic echo /hsmm/model needs hsmm_msgs. -->
  <exec_depend>hsmm_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
