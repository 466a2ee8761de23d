<mujoco model="axisangle">
  <!-- axis-angle orientations in degrees -->
  <compiler angle="degree"/>
  <worldbody>
    <body name="base" pos="0.01 0.02 0.03" axisangle="1 2 0 30">
      <geom type="box" size="0.02 0.01 0.005"/>
      <body name="link1" pos="0 0.004 0.05" axisangle="0 1 1 -45">
        <joint name="j1" axis="0 1 0" range="-17 80"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.04" size="0.005"/>
        <body name="link2" pos="0.002 0 0.04" axisangle="1 0 0 20">
          <joint name="j2" axis="1 1 0" pos="0 0 0.003" range="0 69"/>
          <geom type="capsule" size="0.004 0.015" pos="0 0 0.015" axisangle="0.3 0.4 1 75"/>
          <site name="tip2" pos="0.001 0 0.03" axisangle="0 0 1 90"/>
          <body name="link3" pos="0 0.001 0.03" axisangle="1 1 1 15">
            <joint name="j3" type="slide" axis="0.2 0 1" range="0 0.01"/>
            <geom type="sphere" size="0.004" pos="0 0 0.005"/>
            <site name="tip3" pos="0 0 0.01"/>
          </body>
        </body>
      </body>
      <body name="side" pos="0.03 0 0.02" axisangle="2 -1 0.5 60">
        <joint name="s1" axis="0 0 1" pos="0.002 0 0" range="-46 29"/>
        <geom type="cylinder" size="0.004 0.01" pos="0 0 0.01"/>
        <body name="side_tip" pos="0 0.003 0.04" axisangle="0 1 0 -35">
          <site name="side_site" pos="0 0 0.005" axisangle="0 0 1 90"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
