<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>degwec_foxglove</name>
  <version>0.1.0</version>
  <description>Live view of the DEG-WEC system in Foxglove: every topic served over the Foxglove WebSocket protocol with its ros2msg schema and CDR payload, and the Foxglove layout of the system.</description>
  <maintainer email="degwec-maintainers@users.noreply.github.com">DEG-WEC MPC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>degwec_ros</exec_depend>
  <exec_depend>degwec_bag</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
