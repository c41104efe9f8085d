<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>agg_core</name>
  <version>0.1.0</version>
  <description>The pure core shared by the packages: 2D and 3D morphology, gradation, instance metrics, units, rig constants, stamp pairing. No ROS.</description>
  <maintainer email="agg@example.invalid">agg maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-fpsample-pip</exec_depend>
  <exec_depend>python3-laspy-pip</exec_depend>
  <exec_depend>python3-pye57-pip</exec_depend>
  <exec_depend>python3-lazrs-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-open3d-pip</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-pycocotools-pip</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-torch-pip</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
