<mujoco model="equality">
  <!-- joint equalities: one whose joint1 follows a proximal joint2, one written the other way
       round, both with references (qpos0) away from zero, and one inactive -->
  <compiler angle="radian"/>
  <worldbody>
    <body name="base">
      <geom type="box" size="0.02 0.02 0.01"/>
      <body name="prox" pos="0 0 0.02" euler="0.1 0 0">
        <joint name="mcp" axis="1 0 0" range="0 1.4" ref="0.2"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.04" size="0.005"/>
        <body name="mid" pos="0 0 0.04">
          <joint name="pip" axis="1 0 0" range="0 1.5" ref="0.1"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.005"/>
          <body name="dist" pos="0 0 0.03" euler="0 0.2 0">
            <joint name="dip" axis="1 0 0" range="0 1.2" ref="-0.15"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.02" size="0.004"/>
            <site name="tip" pos="0 0 0.02"/>
          </body>
        </body>
      </body>
      <body name="thumb" pos="0.03 0 0.01" euler="0 0.5 0">
        <joint name="th_rot" axis="0 0 1" range="-0.5 0.8"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.005"/>
        <body name="th_dist" pos="0 0 0.03">
          <joint name="th_flex" axis="1 0 0" range="0 1.1" ref="0.3"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.005"/>
          <body name="th_tip" pos="0 0 0.03">
            <joint name="th_loose" axis="0 1 0" range="-0.3 0.3"/>
            <geom type="sphere" size="0.004"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="dip" joint2="pip" polycoef="0.05 0.8 0 0 0"/>
    <joint joint1="th_rot" joint2="th_flex" polycoef="-0.1 0.5 0 0 0"/>
    <joint joint1="th_loose" joint2="th_flex" polycoef="0 1 0 0 0" active="false"/>
  </equality>
</mujoco>
