<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>agg_eval</name>
  <version>0.1.0</version>
  <description>Evaluations (`agg eval ...`) of every stage against the ground truth stored with datasets and bags; never runs the simulator.</description>
  <maintainer email="agg@example.invalid">agg maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>agg_msgs</exec_depend>
  <exec_depend>agg_core</exec_depend>
  <exec_depend>agg_ros</exec_depend>
  <exec_depend>agg_tools</exec_depend>
  <exec_depend>agg_segment2d</exec_depend>
  <exec_depend>agg_recon3d</exec_depend>
  <exec_depend>agg_seg3d</exec_depend>
  <exec_depend>agg_complete</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-open3d-pip</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
