<?xml version="1.0"?>
<!-- A finger with a prismatic joint between revolute ones, each placed at an angle: the
     chain walk's prismatic and rotated placements (tests/measure/test_chain.py). -->
<robot name="slider">
  <link name="palm"/>
  <joint name="thumb_j1" type="revolute"><parent link="palm"/><child link="thumb_l1"/>
    <origin xyz="0.02 0.03 0" rpy="0.3 0 0.2"/><axis xyz="1 0 0"/><limit lower="0" upper="1.5708" effort="1" velocity="1"/></joint>
  <link name="thumb_l1"/>
  <joint name="thumb_tip_joint" type="fixed"><parent link="thumb_l1"/><child link="thumb_tip"/><origin xyz="0 0 0.05"/></joint>
  <link name="thumb_tip"/>
  <joint name="index_j1" type="revolute"><parent link="palm"/><child link="index_l1"/>
    <origin xyz="0 0 0.08" rpy="0 0.4 0"/><axis xyz="0 1 0"/><limit lower="-0.5" upper="1.2" effort="1" velocity="1"/></joint>
  <link name="index_l1"/>
  <joint name="index_slide" type="prismatic"><parent link="index_l1"/><child link="index_l2"/>
    <origin xyz="0 0.01 0.04" rpy="0.1 -0.2 0.3"/><axis xyz="0 0.6 0.8"/><limit lower="0" upper="0.02" effort="1" velocity="1"/></joint>
  <link name="index_l2"/>
  <joint name="index_j3" type="revolute"><parent link="index_l2"/><child link="index_l3"/>
    <origin xyz="0 0 0.03"/><axis xyz="1 0 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
  <link name="index_l3"/>
  <joint name="index_tip_joint" type="fixed"><parent link="index_l3"/><child link="index_tip"/><origin xyz="0 0 0.02"/></joint>
  <link name="index_tip"/>
</robot>
