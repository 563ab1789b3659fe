<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>degwec_experiments</name>
  <version>0.1.0</version>
  <description>The paper's experiments (ground truth, horizon, Pareto, weight and forecast studies on a parallel, resumable case runner) and the report of a recorded run.</description>
  <maintainer email="degwec-maintainers@users.noreply.github.com">DEG-WEC MPC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>degwec_ros</exec_depend>
  <exec_depend>degwec_plant</exec_depend>
  <exec_depend>degwec_mpc</exec_depend>
  <exec_depend>degwec_weight_ctrl</exec_depend>
  <exec_depend>degwec_bag</exec_depend>
  <exec_depend>degwec_estimator</exec_depend>
  <exec_depend>degwec_system</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
