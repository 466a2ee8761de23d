<mujoco>
  <body name="inc_prox" childclass="inc" pos="0.01 0 0.02" euler="0.3 -0.2 0.5">
    <joint name="inc_j1"/>
    <geom/>
    <body name="inc_dist" pos="0 0 0.025" euler="-0.2 0.6 0">
      <joint name="inc_j2" axis="1 0 0"/>
      <geom/>
      <site name="inc_tip" pos="0 0 0.025"/>
    </body>
  </body>
</mujoco>
