<mujoco model="ref_range">
  <!-- joint ref (hinge and slide), range, pos and axis; several joints in one body, chained in
       order; a body without joints between jointed bodies -->
  <compiler angle="radian"/>
  <worldbody>
    <body name="base" pos="0 0.01 0" quat="0.9 0 0.3 0.1">
      <geom type="box" size="0.02 0.02 0.01"/>
      <body name="two_dof" pos="0.01 0 0.03" euler="0.2 0 -0.1">
        <joint name="yaw" axis="0 0 1" pos="0.001 0.002 0" range="-0.5 0.5" ref="0.3"/>
        <joint name="pitch" axis="0 1 0.3" pos="0 0 0.004" range="-0.2 1.5" ref="-0.4"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.04" size="0.006"/>
        <body name="spacer" pos="0 0 0.04" euler="0.1 0.2 0">
          <geom type="sphere" size="0.005"/>
          <body name="slider" pos="0 0.003 0.01">
            <joint name="slide" type="slide" axis="0 0.3 1" pos="0.01 0 0" range="-0.01 0.02" ref="0.005"/>
            <joint name="roll" axis="1 0 0" pos="0 0.002 0.003" range="0 1" ref="0.25"/>
            <geom type="box" size="0.004 0.004 0.01" pos="0 0 0.01"/>
            <site name="slider_tip" pos="0 0 0.02"/>
          </body>
        </body>
      </body>
      <body name="plain" pos="-0.01 0 0.03">
        <joint name="plain_flex" axis="-1 0 0" range="-1 1"/>
        <geom type="capsule" size="0.004 0.01" pos="0 0 0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
