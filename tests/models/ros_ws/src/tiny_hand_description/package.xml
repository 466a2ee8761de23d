<?xml version="1.0"?>
<package format="3">
  <name>tiny_hand_description</name>
  <version>0.1.0</version>
  <description>A three-digit test hand laid out as a ROS description package.</description>
  <maintainer email="none@example.org">none</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <exec_depend>xacro</exec_depend>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
