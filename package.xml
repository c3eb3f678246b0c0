<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>smrac_ros</name>
  <version>0.1.0</version>
  <description>Structured Model Reference Adaptive Control (Subbarao and Junkins) for a class of
    nonlinear systems, with the F/A-18-like 9-g turn of the paper, as a ROS 2 node stack.</description>
  <maintainer email="smrac-ros@example.com">smrac_ros team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- the campaign tool also needs dask[distributed], pyarrow, tqdm and numba, and plant.backend jsbsim the
       jsbsim package (requirements.txt pins them; pip) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
