<mujoco model="euler_xyz_upper">
  <!-- euler angles, eulerseq XYZ, angle radian -->
  <compiler angle="radian" eulerseq="XYZ"/>
  <worldbody>
    <body name="base" pos="0.01 0.02 0.03" euler="0.3 -0.5 0.7">
      <geom type="box" size="0.02 0.01 0.005"/>
      <body name="link1" pos="0 0.004 0.05" euler="0.1 0.2 -0.4">
        <joint name="j1" axis="0 1 0" range="-0.3 1.4"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.04" size="0.005"/>
        <body name="link2" pos="0.002 0 0.04" euler="-0.6 0.3 0.2">
          <joint name="j2" axis="1 1 0" pos="0 0 0.003" range="0 1.2"/>
          <geom type="capsule" size="0.004 0.015" pos="0 0 0.015" euler="0.5 0 -0.3"/>
          <site name="tip2" pos="0.001 0 0.03" euler="0.2 0.9 -0.1"/>
          <body name="link3" pos="0 0.001 0.03" euler="0 0.4 0.25">
            <joint name="j3" type="slide" axis="0.2 0 1" range="0 0.01"/>
            <geom type="sphere" size="0.004" pos="0 0 0.005"/>
            <site name="tip3" pos="0 0 0.01"/>
          </body>
        </body>
      </body>
      <body name="side" pos="0.03 0 0.02" euler="1.1 -0.2 0.6">
        <joint name="s1" axis="0 0 1" pos="0.002 0 0" range="-0.8 0.5"/>
        <geom type="cylinder" size="0.004 0.01" pos="0 0 0.01"/>
        <body name="side_tip" pos="0 0.003 0.04" euler="-0.3 -0.7 0.4">
          <site name="side_site" pos="0 0 0.005" euler="0.2 0.9 -0.1"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
