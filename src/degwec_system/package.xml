<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>degwec_system</name>
  <version>0.1.0</version>
  <description>The DEG-WEC system as a whole: the scenario, the offline closed loop, the node processes of degwec run with their supervision, and the launch plan.</description>
  <maintainer email="degwec-maintainers@users.noreply.github.com">DEG-WEC MPC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>degwec_ros</exec_depend>
  <exec_depend>degwec_plant</exec_depend>
  <exec_depend>degwec_mpc</exec_depend>
  <exec_depend>degwec_weight_ctrl</exec_depend>
  <exec_depend>degwec_bag</exec_depend>
  <exec_depend>degwec_foxglove</exec_depend>
  <exec_depend>degwec_estimator</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
