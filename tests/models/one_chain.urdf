<?xml version="1.0"?>
<robot name="one_chain">
  <link name="base"/><link name="a"/><link name="b"/>
  <joint name="only" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="1" effort="1" velocity="1"/></joint>
  <joint name="welded" type="fixed"><parent link="base"/><child link="b"/><origin xyz="0 0.02 0.05"/></joint>
</robot>
