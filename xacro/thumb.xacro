<?xml version="1.0"?>
<!--
  The thumb of the paper (Kang et al., Tables 5 and 7), 4-DoF or 5-DoF; its base is the hand
  frame origin P_o.

  4-DoF thumb (Table 7)                      5-DoF thumb (Table 5)
    row joint          paper   alpha  a       row joint          paper    alpha  a
    1   thumb_cmc_or   theta1'  0     a0'     1   thumb_cmc_or   theta1'   0     a0'
    2   thumb_cmc_aa   theta2' -pi/2  a1'     2   thumb_cmc_fe   theta2'  -pi/2  a1'
    3   thumb_mcp_fe   theta3'  pi/2  a2'     3   (fixed)        pi/2      pi/2  a2'
    4   thumb_ip_fe    theta4'  0     a3'     4   thumb_mcp_aa   theta4'   pi/2  0
    tip thumb_tip               0     a4'     5   (fixed)        -pi/2    -pi/2  0
                                              6   thumb_mcp_fe   theta6'  -pi/2  0
                                              7   thumb_ip_fe    theta7'   0     a6'
                                              tip thumb_tip                0     a7'

  Joint ranges follow the reading of Table 10 in docs/reproduction.md (its row labels are
  swapped): the 4-DoF thumb has theta1' in [0, pi/2] and the rest in [-pi/2, 0]; the 5-DoF thumb
  has theta4' in [-pi/6, pi/6] and the rest as the 4-DoF one.
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">

  <xacro:macro name="thumb"
               params="dof parent a0 a1 a2 a3 a4 radius
                       or_lower or_upper cmc_lower cmc_upper mcp_aa_lower mcp_aa_upper
                       mcp_lower mcp_upper ip_lower ip_upper">
    <xacro:dh_revolute name="thumb_cmc_or" parent="${parent}" child="thumb_metacarpal_base"
                       alpha="0" a="${a0}" lower="${or_lower}" upper="${or_upper}"
                       length="${a1}" radius="${radius}" material="thumb_orange"/>
    <xacro:if value="${dof == 4}">
      <xacro:dh_revolute name="thumb_cmc_aa" parent="thumb_metacarpal_base"
                         child="thumb_metacarpal" alpha="${-pi / 2}" a="${a1}"
                         lower="${cmc_lower}" upper="${cmc_upper}"
                         length="${a2}" radius="${radius}" material="thumb_orange"/>
      <xacro:dh_revolute name="thumb_mcp_fe" parent="thumb_metacarpal"
                         child="thumb_proximal" alpha="${pi / 2}" a="${a2}"
                         lower="${mcp_lower}" upper="${mcp_upper}"
                         length="${a3}" radius="${radius}" material="thumb_orange"/>
      <xacro:dh_revolute name="thumb_ip_fe" parent="thumb_proximal"
                         child="thumb_distal" alpha="0" a="${a3}"
                         lower="${ip_lower}" upper="${ip_upper}"
                         length="${a4}" radius="${radius}" material="thumb_orange"/>
      <xacro:dh_tip name="thumb_tip" parent="thumb_distal" a="${a4}" radius="${radius}"/>
    </xacro:if>
    <xacro:if value="${dof == 5}">
      <xacro:dh_revolute name="thumb_cmc_fe" parent="thumb_metacarpal_base"
                         child="thumb_metacarpal" alpha="${-pi / 2}" a="${a1}"
                         lower="${cmc_lower}" upper="${cmc_upper}"
                         length="${a2}" radius="${radius}" material="thumb_orange"/>
      <xacro:dh_fixed name="thumb_mcp_twist" parent="thumb_metacarpal"
                      child="thumb_mcp_base" alpha="${pi / 2}" a="${a2}" theta="${pi / 2}"
                      length="0" radius="${radius}" material="thumb_orange"/>
      <xacro:dh_revolute name="thumb_mcp_aa" parent="thumb_mcp_base" child="thumb_mcp"
                         alpha="${pi / 2}" a="0" lower="${mcp_aa_lower}" upper="${mcp_aa_upper}"
                         length="0" radius="${radius}" material="thumb_orange"/>
      <xacro:dh_fixed name="thumb_mcp_untwist" parent="thumb_mcp" child="thumb_mcp_fe_base"
                      alpha="${-pi / 2}" a="0" theta="${-pi / 2}"
                      length="0" radius="${radius}" material="thumb_orange"/>
      <xacro:dh_revolute name="thumb_mcp_fe" parent="thumb_mcp_fe_base" child="thumb_proximal"
                         alpha="${-pi / 2}" a="0" lower="${mcp_lower}" upper="${mcp_upper}"
                         length="${a3}" radius="${radius}" material="thumb_orange"/>
      <xacro:dh_revolute name="thumb_ip_fe" parent="thumb_proximal" child="thumb_distal"
                         alpha="0" a="${a3}" lower="${ip_lower}" upper="${ip_upper}"
                         length="${a4}" radius="${radius}" material="thumb_orange"/>
      <xacro:dh_tip name="thumb_tip" parent="thumb_distal" a="${a4}" radius="${radius}"/>
    </xacro:if>
    <xacro:unless value="${dof in (4, 5)}">
      <xacro:property name="_bad" value="${xacro.fatal('thumb: dof must be 4 or 5')}"/>
    </xacro:unless>
  </xacro:macro>

</robot>
