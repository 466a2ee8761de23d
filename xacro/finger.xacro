<?xml version="1.0"?>
<!--
  A finger of the paper (Kang et al., Tables 6 and 8), 3-DoF or 4-DoF.

    DH row  joint          paper   motion
    base    <f>_base_joint  -      translation (0, y, knuckle_height) from the palm
    1       (fixed)         theta1 = pi/2, alpha0 = pi/2
    2       <f>_mcp_aa      theta2 abduction/adduction, alpha1 = pi/2
    3       <f>_mcp_fe      theta3 flexion/extension,   alpha2 = -pi/2
    4       <f>_pip_fe      theta4 flexion/extension,   a3
    5       <f>_dip_fe      theta5 flexion/extension,   a4      (4-DoF only)
    tip     <f>_tip         a4 (3-DoF) or a5 (4-DoF)

  The table's row-2 offsets (a1, d2) cannot place the fingers side by side along y_o, so the
  base translation does it and a1 = d2 = 0 (see docs/reproduction.md). At the zero posture the
  finger points along +z_o and flexion (negative theta) moves it toward +x_o, the palm side.
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">

  <xacro:macro name="finger"
               params="prefix dof parent y knuckle_height a3 a4 a5 radius
                       aa_lower aa_upper mcp_lower mcp_upper pip_lower pip_upper
                       dip_lower dip_upper">
    <joint name="${prefix}_base_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}_base"/>
      <origin xyz="0 ${y} ${knuckle_height}" rpy="0 0 0"/>
    </joint>
    <link name="${prefix}_base"/>

    <xacro:dh_fixed name="${prefix}_knuckle_joint" parent="${prefix}_base"
                    child="${prefix}_knuckle" alpha="${pi / 2}" a="0" theta="${pi / 2}"
                    length="0" radius="${radius}" material="finger_blue"/>
    <xacro:dh_revolute name="${prefix}_mcp_aa" parent="${prefix}_knuckle"
                       child="${prefix}_mcp" alpha="${pi / 2}" a="0"
                       lower="${aa_lower}" upper="${aa_upper}"
                       length="0" radius="${radius}" material="finger_blue"/>
    <xacro:dh_revolute name="${prefix}_mcp_fe" parent="${prefix}_mcp"
                       child="${prefix}_proximal" alpha="${-pi / 2}" a="0"
                       lower="${mcp_lower}" upper="${mcp_upper}"
                       length="${a3}" radius="${radius}" material="finger_blue"/>
    <xacro:if value="${dof == 4}">
      <xacro:dh_revolute name="${prefix}_pip_fe" parent="${prefix}_proximal"
                         child="${prefix}_middle" alpha="0" a="${a3}"
                         lower="${pip_lower}" upper="${pip_upper}"
                         length="${a4}" radius="${radius}" material="finger_blue"/>
      <xacro:dh_revolute name="${prefix}_dip_fe" parent="${prefix}_middle"
                         child="${prefix}_distal" alpha="0" a="${a4}"
                         lower="${dip_lower}" upper="${dip_upper}"
                         length="${a5}" radius="${radius}" material="finger_blue"/>
      <xacro:dh_tip name="${prefix}_tip" parent="${prefix}_distal" a="${a5}" radius="${radius}"/>
    </xacro:if>
    <xacro:if value="${dof == 3}">
      <xacro:dh_revolute name="${prefix}_pip_fe" parent="${prefix}_proximal"
                         child="${prefix}_distal" alpha="0" a="${a3}"
                         lower="${pip_lower}" upper="${pip_upper}"
                         length="${a4}" radius="${radius}" material="finger_blue"/>
      <xacro:dh_tip name="${prefix}_tip" parent="${prefix}_distal" a="${a4}" radius="${radius}"/>
    </xacro:if>
    <xacro:unless value="${dof in (3, 4)}">
      <xacro:property name="_bad" value="${xacro.fatal('finger ' + prefix + ': dof must be 3 or 4')}"/>
    </xacro:unless>
  </xacro:macro>

</robot>
