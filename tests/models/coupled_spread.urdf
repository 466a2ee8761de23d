<?xml version="1.0"?>
<robot name="coupled_spread">
  <!-- One spread motor moves index and middle (a mimic across branches); the ring's PIP
       follows its MCP on its own chain (a mimic Pinocchio expresses). -->
  <link name="base"><collision><origin xyz="0 0 0.04"/><geometry><box size="0.02 0.08 0.08"/></geometry></collision></link>
  <link name="thumb_l0"/>
  <link name="thumb_l1"/>
  <link name="thumb_l2"><collision><origin xyz="0 0.012 0"/><geometry><box size="0.01 0.025 0.01"/></geometry></collision></link>
  <link name="thumb_tip"/>
  <joint name="thumb_cmc" type="revolute"><parent link="base"/><child link="thumb_l0"/>
    <origin xyz="0.01 0.03 0.02" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-0.5" upper="1.0" effort="1" velocity="1"/></joint>
  <joint name="thumb_mcp" type="revolute"><parent link="thumb_l0"/><child link="thumb_l1"/>
    <origin xyz="0 0.035 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.2" upper="1.0" effort="1" velocity="1"/></joint>
  <joint name="thumb_ip" type="revolute"><parent link="thumb_l1"/><child link="thumb_l2"/>
    <origin xyz="0 0.03 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="thumb_tip_joint" type="fixed"><parent link="thumb_l2"/><child link="thumb_tip"/><origin xyz="0 0.025 0"/></joint>
  <link name="middle_l0"/>
  <link name="middle_l1"/>
  <link name="middle_l2"><collision><origin xyz="0 0 0.012"/><geometry><box size="0.01 0.01 0.025"/></geometry></collision></link>
  <link name="middle_tip"/>
  <joint name="middle_spread" type="revolute"><parent link="base"/><child link="middle_l0"/>
    <origin xyz="0 0.0 0.08" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.3" upper="0.3" effort="1" velocity="1"/>
    <mimic joint="index_spread" multiplier="-1" offset="0"/></joint>
  <joint name="middle_mcp" type="revolute"><parent link="middle_l0"/><child link="middle_l1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="middle_pip" type="revolute"><parent link="middle_l1"/><child link="middle_l2"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="middle_tip_joint" type="fixed"><parent link="middle_l2"/><child link="middle_tip"/><origin xyz="0 0 0.025"/></joint>
  <link name="index_l0"/>
  <link name="index_l1"/>
  <link name="index_l2"><collision><origin xyz="0 0 0.012"/><geometry><box size="0.01 0.01 0.025"/></geometry></collision></link>
  <link name="index_tip"/>
  <joint name="index_spread" type="revolute"><parent link="base"/><child link="index_l0"/>
    <origin xyz="0 0.022 0.08" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.3" upper="0.3" effort="1" velocity="1"/></joint>
  <joint name="index_mcp" type="revolute"><parent link="index_l0"/><child link="index_l1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="index_pip" type="revolute"><parent link="index_l1"/><child link="index_l2"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="index_tip_joint" type="fixed"><parent link="index_l2"/><child link="index_tip"/><origin xyz="0 0 0.025"/></joint>
  <link name="ring_l0"/>
  <link name="ring_l1"/>
  <link name="ring_l2"><collision><origin xyz="0 0 0.012"/><geometry><box size="0.01 0.01 0.025"/></geometry></collision></link>
  <link name="ring_tip"/>
  <joint name="ring_spread" type="revolute"><parent link="base"/><child link="ring_l0"/>
    <origin xyz="0 -0.022 0.08" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.3" upper="0.3" effort="1" velocity="1"/></joint>
  <joint name="ring_mcp" type="revolute"><parent link="ring_l0"/><child link="ring_l1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="ring_pip" type="revolute"><parent link="ring_l1"/><child link="ring_l2"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="1.5" effort="1" velocity="1"/>
    <mimic joint="ring_mcp" multiplier="0.8" offset="0.1"/></joint>
  <joint name="ring_tip_joint" type="fixed"><parent link="ring_l2"/><child link="ring_tip"/><origin xyz="0 0 0.025"/></joint>
</robot>
