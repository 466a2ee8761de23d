<?xml version="1.0"?>
<!--
  Modified (Craig) Denavit-Hartenberg rows as URDF joints.

  One row i of a DH table is  T_{i-1,i} = RotX(alpha) * TransX(a) * RotZ(theta) * TransZ(d).
  RotX and TransX commute, and so do RotZ and TransZ, so a revolute row is a URDF joint whose
  origin is  xyz = (a, -d sin(alpha), d cos(alpha)), rpy = (alpha, 0, 0)  and whose axis is +z of
  the child link. A row with a constant theta is two fixed joints (RotX part, then RotZ part),
  which Pinocchio folds into frames.

  Every link gets a capsule-like cylinder along its own +x axis, from its origin to the next
  joint (the next row's a), so the hand can be looked at.
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">

  <xacro:property name="dh_radius_ratio" value="0.018"/>

  <xacro:macro name="dh_phalanx_visual" params="length radius material">
    <xacro:if value="${length > 0}">
      <visual>
        <origin xyz="${length / 2} 0 0" rpy="0 ${pi / 2} 0"/>
        <geometry><cylinder radius="${radius}" length="${length}"/></geometry>
        <material name="${material}"/>
      </visual>
    </xacro:if>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="${radius * 1.15}"/></geometry>
      <material name="joint_grey"/>
    </visual>
  </xacro:macro>

  <!-- An actuated row: a revolute joint about the child's +z axis. -->
  <xacro:macro name="dh_revolute"
               params="name parent child alpha a d:=0 lower upper length radius material">
    <joint name="${name}" type="revolute">
      <parent link="${parent}"/>
      <child link="${child}"/>
      <origin xyz="${a} ${-d * sin(alpha)} ${d * cos(alpha)}" rpy="${alpha} 0 0"/>
      <axis xyz="0 0 1"/>
      <limit lower="${lower}" upper="${upper}" effort="1" velocity="1"/>
    </joint>
    <link name="${child}">
      <xacro:dh_phalanx_visual length="${length}" radius="${radius}" material="${material}"/>
    </link>
  </xacro:macro>

  <!-- A row with a constant theta: RotX(alpha) TransX(a) TransZ(d), then RotZ(theta). -->
  <xacro:macro name="dh_fixed"
               params="name parent child alpha a d:=0 theta length radius material">
    <joint name="${name}_alpha" type="fixed">
      <parent link="${parent}"/>
      <child link="${child}_alpha"/>
      <origin xyz="${a} ${-d * sin(alpha)} ${d * cos(alpha)}" rpy="${alpha} 0 0"/>
    </joint>
    <link name="${child}_alpha"/>
    <joint name="${name}" type="fixed">
      <parent link="${child}_alpha"/>
      <child link="${child}"/>
      <origin xyz="0 0 0" rpy="0 0 ${theta}"/>
    </joint>
    <link name="${child}">
      <xacro:dh_phalanx_visual length="${length}" radius="${radius}" material="${material}"/>
    </link>
  </xacro:macro>

  <!-- The end of a chain: a fixed frame at distance a along the last link's x axis. -->
  <xacro:macro name="dh_tip" params="name parent a radius">
    <joint name="${name}_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${name}"/>
      <origin xyz="${a} 0 0" rpy="0 0 0"/>
    </joint>
    <link name="${name}">
      <visual>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <geometry><sphere radius="${radius * 1.25}"/></geometry>
        <material name="tip_red"/>
      </visual>
    </link>
  </xacro:macro>

</robot>
