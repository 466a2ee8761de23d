<mujoco model="mesh_ball">
  <!-- mesh geoms (one given its mesh through a default class, one named by file name only),
       a ball joint and a free root joint -->
  <compiler angle="radian" meshdir="parts"/>
  <default>
    <default class="visual">
      <geom type="mesh" mesh="wide_wedge" contype="0" conaffinity="0"/>
    </default>
  </default>
  <asset>
    <mesh name="wide_wedge" file="wedge.obj" scale="1.5 1 1"/>
    <mesh file="wedge.obj"/>
  </asset>
  <worldbody>
    <body name="base" pos="0.02 0 0.1" euler="0.2 0.1 0">
      <freejoint name="float"/>
      <geom class="visual"/>
      <geom type="box" size="0.01 0.01 0.01"/>
      <body name="wrist" pos="0 0 0.02" euler="0 0.3 0">
        <joint name="wrist_ball" type="ball" pos="0 0 0.005"/>
        <geom class="visual"/>
        <body name="finger" pos="0 0.01 0.02">
          <joint name="finger_flex" axis="0 1 0" range="0 1.4"/>
          <geom type="mesh" mesh="wedge"/>
          <site name="finger_tip" pos="0 0 0.02"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
