<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>reachable_space_ros</name>
  <version>0.1.0</version>
  <description>
    Live reachable-space polytopes of robot arms (Skuric, Padois, Daney 2022): the space the end
    effector or the links can reach within a short horizon, as a convex polytope (vertices,
    triangles and half-spaces), published as visualization markers and an H-rep message.
  </description>
  <maintainer email="maintainers@reachable-space-ros.dev">reachable_space_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <depend>rclpy</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>shape_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>rcl_interfaces</depend>
  <depend>reachable_space_msgs</depend>

  <!-- headers of the compiled rollout kernel (core/_rollout.cpp; setup.py finds them) -->
  <build_depend>pinocchio</build_depend>
  <build_depend>eigen</build_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>coal</exec_depend>
  <exec_depend>example-robot-data</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-osqp-pip</exec_depend>
  <exec_depend>python3-highspy-pip</exec_depend>
  <exec_depend>python3-cvxopt</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-pyarrow-pip</exec_depend>
  <exec_depend>python3-dask-distributed-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pycapacity-pip</test_depend>
  <test_depend>python3-websockets</test_depend>
  <test_depend>python3-protobuf</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
