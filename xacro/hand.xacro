<?xml version="1.0"?>
<!--
  The five-digit hand of Kang et al. (IEEE Access 2026) for one of its four cases.

  Build it with `handpinch build` (all four cases into urdf/) or by hand:
    python -m xacro xacro/hand.xacro finger_dof:=4 thumb_dof:=5 hand_length:=0.19

  Lengths are given as ratios of the hand length HL (Tables 3 and 4) and scaled by
  hand_length (default 1.0, the paper's normalised hand). Angles are in radians.
  The root link `palm` is the paper's hand frame P_o x_o y_o z_o: fingers along +z_o, spaced
  along -y_o, palm side +x_o.
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="handpinch_paper_hand">

  <xacro:arg name="finger_dof" default="4"/>
  <xacro:arg name="thumb_dof" default="5"/>
  <xacro:arg name="hand_length" default="1.0"/>

  <!-- finger geometry, ratios of HL -->
  <xacro:arg name="knuckle_height" default="0.55"/>
  <xacro:arg name="finger_spacing" default="0.18"/>
  <xacro:arg name="finger_a3" default="0.23"/>
  <xacro:arg name="finger_a4" default="${0.22 if $(arg finger_dof) == 3 else 0.12}"/>
  <xacro:arg name="finger_a5" default="0.10"/>
  <!-- thumb geometry, ratios of HL: a0', a1', a2', then a3'/a6' and a4'/a7' -->
  <xacro:arg name="thumb_a0" default="0.1"/>
  <xacro:arg name="thumb_a1" default="0.1"/>
  <xacro:arg name="thumb_a2" default="0.24"/>
  <xacro:arg name="thumb_a3" default="0.16"/>
  <xacro:arg name="thumb_a4" default="0.11"/>

  <!-- finger ranges (Table 9) -->
  <xacro:arg name="finger_aa_lower" default="${-pi / 6}"/>
  <xacro:arg name="finger_aa_upper" default="${pi / 6}"/>
  <xacro:arg name="finger_mcp_lower" default="${-pi / 2}"/>
  <xacro:arg name="finger_mcp_upper" default="${2 * pi / 9}"/>
  <xacro:arg name="finger_pip_lower" default="${-pi / 2}"/>
  <xacro:arg name="finger_pip_upper" default="0"/>
  <xacro:arg name="finger_dip_lower" default="${-pi / 2}"/>
  <xacro:arg name="finger_dip_upper" default="0"/>
  <!-- thumb ranges (Table 10, read as in docs/reproduction.md) -->
  <xacro:arg name="thumb_or_lower" default="0"/>
  <xacro:arg name="thumb_or_upper" default="${pi / 2}"/>
  <xacro:arg name="thumb_cmc_lower" default="${-pi / 2}"/>
  <xacro:arg name="thumb_cmc_upper" default="0"/>
  <xacro:arg name="thumb_mcp_aa_lower" default="${-pi / 6}"/>
  <xacro:arg name="thumb_mcp_aa_upper" default="${pi / 6}"/>
  <xacro:arg name="thumb_mcp_lower" default="${-pi / 2}"/>
  <xacro:arg name="thumb_mcp_upper" default="0"/>
  <xacro:arg name="thumb_ip_lower" default="${-pi / 2}"/>
  <xacro:arg name="thumb_ip_upper" default="0"/>

  <xacro:include filename="dh.xacro"/>
  <xacro:include filename="finger.xacro"/>
  <xacro:include filename="thumb.xacro"/>

  <xacro:property name="hl" value="${float($(arg hand_length))}"/>
  <xacro:property name="radius" value="${dh_radius_ratio * hl}"/>
  <xacro:property name="kh" value="${$(arg knuckle_height) * hl}"/>
  <xacro:property name="sp" value="${$(arg finger_spacing) * hl}"/>

  <material name="palm_grey"><color rgba="0.75 0.75 0.78 1"/></material>
  <material name="joint_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="finger_blue"><color rgba="0.30 0.50 0.85 1"/></material>
  <material name="thumb_orange"><color rgba="0.95 0.55 0.20 1"/></material>
  <material name="tip_red"><color rgba="0.85 0.15 0.15 1"/></material>

  <!-- The palm: a thin plate behind the finger bases (x_o < 0), from the wrist to the knuckles. -->
  <link name="palm">
    <visual>
      <origin xyz="${-0.03 * hl} ${-1.5 * sp} ${kh / 2}" rpy="0 0 0"/>
      <geometry><box size="${0.05 * hl} ${3 * sp + 0.08 * hl} ${kh}"/></geometry>
      <material name="palm_grey"/>
    </visual>
  </link>

  <xacro:macro name="paper_finger" params="prefix k">
    <xacro:finger prefix="${prefix}" dof="$(arg finger_dof)" parent="palm"
                  y="${-k * sp}" knuckle_height="${kh}"
                  a3="${$(arg finger_a3) * hl}" a4="${$(arg finger_a4) * hl}"
                  a5="${$(arg finger_a5) * hl}" radius="${radius}"
                  aa_lower="$(arg finger_aa_lower)" aa_upper="$(arg finger_aa_upper)"
                  mcp_lower="$(arg finger_mcp_lower)" mcp_upper="$(arg finger_mcp_upper)"
                  pip_lower="$(arg finger_pip_lower)" pip_upper="$(arg finger_pip_upper)"
                  dip_lower="$(arg finger_dip_lower)" dip_upper="$(arg finger_dip_upper)"/>
  </xacro:macro>

  <xacro:paper_finger prefix="index" k="0"/>
  <xacro:paper_finger prefix="middle" k="1"/>
  <xacro:paper_finger prefix="ring" k="2"/>
  <xacro:paper_finger prefix="little" k="3"/>

  <xacro:thumb dof="$(arg thumb_dof)" parent="palm"
               a0="${$(arg thumb_a0) * hl}" a1="${$(arg thumb_a1) * hl}"
               a2="${$(arg thumb_a2) * hl}" a3="${$(arg thumb_a3) * hl}"
               a4="${$(arg thumb_a4) * hl}" radius="${radius}"
               or_lower="$(arg thumb_or_lower)" or_upper="$(arg thumb_or_upper)"
               cmc_lower="$(arg thumb_cmc_lower)" cmc_upper="$(arg thumb_cmc_upper)"
               mcp_aa_lower="$(arg thumb_mcp_aa_lower)" mcp_aa_upper="$(arg thumb_mcp_aa_upper)"
               mcp_lower="$(arg thumb_mcp_lower)" mcp_upper="$(arg thumb_mcp_upper)"
               ip_lower="$(arg thumb_ip_lower)" ip_upper="$(arg thumb_ip_upper)"/>

</robot>
