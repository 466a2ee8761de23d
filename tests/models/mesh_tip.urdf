<?xml version="1.0"?>
<!-- mini_hand with a distal link l1 that is only a mesh: a rod 0..30 mm along x, scaled 1.5 along x and turned onto z -->
<robot name="mesh_tip">
  <link name="base"/>
  <link name="l0"/>
  <link name="l1"><visual><origin xyz="0 0 0.002" rpy="0 -1.5707963267948966 0"/><geometry><mesh filename="meshes/rod.stl" scale="1.5 1 1"/></geometry></visual></link>
  <joint name="j0" type="revolute"><parent link="base"/><child link="l0"/>
    <origin xyz="0 0.02 0.08" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="j1" type="revolute"><parent link="l0"/><child link="l1"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <link name="l2"/>
  <link name="l3"><collision><origin xyz="0 0 0.015"/><geometry><box size="0.01 0.01 0.03"/></geometry></collision></link>
  <joint name="j2" type="revolute"><parent link="base"/><child link="l2"/>
    <origin xyz="0 0.0 0.08" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <link name="l4"/>
  <link name="l5"><collision><origin xyz="0 0 0.015"/><geometry><box size="0.01 0.01 0.03"/></geometry></collision></link>
  <joint name="j4" type="revolute"><parent link="base"/><child link="l4"/>
    <origin xyz="0 -0.02 0.08" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="j5" type="revolute"><parent link="l4"/><child link="l5"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <link name="l6"/>
  <link name="l7"><collision><origin xyz="0 0.015 0"/><geometry><box size="0.01 0.03 0.01"/></geometry></collision></link>
  <joint name="j6" type="revolute"><parent link="base"/><child link="l6"/>
    <origin xyz="0 0.03 0.02" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-0.5" upper="1.0" effort="1" velocity="1"/></joint>
  <joint name="j7" type="revolute"><parent link="l6"/><child link="l7"/>
    <origin xyz="0 0.04 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
</robot>
