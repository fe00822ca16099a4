<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rov_bringup</name>
  <version>0.1.0</version>
  <description>Starts and evaluates the system: scenario composition and validation, the graph launcher (ROS environment, parameter files, processes, monitor), the in-process closed loop, bag series, metrics and figures. The only package that uses both rov_sim and rov_control.</description>
  <maintainer email="rov-cbf@example.org">ROV adaptive-CBF maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rov_msgs_py</exec_depend>
  <exec_depend>rov_sim</exec_depend>
  <exec_depend>rov_control</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <!-- the live view (rov_bringup.live_view_node): the official Foxglove SDK from PyPI -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <!-- ros2 launch of the files in launch/ (not in the PyPI wheels; a full ROS 2 install has it) -->
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
