<?xml version="1.0"?>
<!-- One digit: abduction, then two flexion joints about the local y axis. -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="digit" params="prefix xyz rpy length tip_link">
    <link name="${prefix}_base"/>
    <link name="${prefix}_proximal">
      <collision><origin xyz="0 0 ${length / 2}"/><geometry><box size="0.01 0.01 ${length}"/></geometry></collision>
    </link>
    <link name="${prefix}_distal">
      <collision><geometry><mesh filename="package://tiny_hand_description/meshes/tip.stl"/></geometry></collision>
    </link>
    <joint name="${prefix}_j1" type="revolute">
      <parent link="palm"/><child link="${prefix}_base"/>
      <origin xyz="${xyz}" rpy="${rpy}"/><axis xyz="1 0 0"/>
      <limit lower="-0.3" upper="0.3" effort="1" velocity="1"/>
    </joint>
    <joint name="${prefix}_j2" type="revolute">
      <parent link="${prefix}_base"/><child link="${prefix}_proximal"/>
      <origin xyz="0 0 0"/><axis xyz="0 1 0"/>
      <limit lower="0.0" upper="1.5" effort="1" velocity="1"/>
    </joint>
    <joint name="${prefix}_j3" type="revolute">
      <parent link="${prefix}_proximal"/><child link="${prefix}_distal"/>
      <origin xyz="0 0 ${length}"/><axis xyz="0 1 0"/>
      <limit lower="0.0" upper="1.5" effort="1" velocity="1"/>
    </joint>
    <xacro:if value="${tip_link}">
      <link name="${prefix}_tip"/>
      <joint name="${prefix}_tip_joint" type="fixed">
        <parent link="${prefix}_distal"/><child link="${prefix}_tip"/>
        <origin xyz="0 0 0.02"/>
      </joint>
    </xacro:if>
  </xacro:macro>
</robot>
