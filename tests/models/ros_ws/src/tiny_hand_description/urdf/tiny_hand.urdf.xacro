<?xml version="1.0"?>
<!-- A thumb and two fingers. The thumb has no tip link: its tip is the end of meshes/tip.stl. -->
<robot name="tiny_hand" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="finger_length" default="0.04"/>
  <xacro:property name="length" value="$(arg finger_length)"/>
  <xacro:include filename="$(find tiny_hand_description)/urdf/finger.xacro"/>

  <link name="palm">
    <visual><origin xyz="0 0 0.04"/><geometry><box size="0.02 0.05 0.08"/></geometry></visual>
  </link>
  <xacro:digit prefix="index" xyz="0 0.01 0.08" rpy="0 0 0" length="${length}" tip_link="true"/>
  <xacro:digit prefix="middle" xyz="0 -0.01 0.08" rpy="0 0 0" length="${length}" tip_link="true"/>
  <xacro:digit prefix="thumb" xyz="0 0.03 0.02" rpy="-1.5708 0 0" length="${0.75 * length}" tip_link="false"/>
</robot>
