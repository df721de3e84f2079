<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>spindle_sim</name>
  <version>0.1.0</version>
  <description>
    Nonlinear rotor-bearing simulation of a motorized spindle whose bearing fits (outer-ring
    clearance, inner-ring interference) set its support stiffness; publishes laser-vibrometer-style
    shaft displacement, spectra and diagnostics, records MCAP.
  </description>
  <maintainer email="dev@spindle.sim">spindle_sim developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- launch/spindle_sim.launch.py (ros2 launch); ament_index_python finds the params file -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- numba, mcap and rosbags have no rosdep keys in Jazzy: pip install -r requirements.txt -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
