<mujoco model="mesh_tip">
  <!-- distal phalanges that are only meshes (a rod 0..30 mm along x, 4 mm thick), turned by
       euler angles: the tip is read from the mesh. rod_long is scaled and shifted (refpos),
       rod_turned also turned (refquat) and placed by a three-angle euler. -->
  <compiler angle="degree" meshdir="parts"/>
  <asset>
    <mesh file="rod.obj"/>
    <mesh name="rod_long" file="rod.obj" scale="2 1 1" refpos="0.01 0 0"/>
    <mesh name="rod_turned" file="rod.obj" scale="1 1.5 1" refpos="0 0.001 0" refquat="0.7071068 0 0 0.7071068"/>
  </asset>
  <worldbody>
    <body name="palm">
      <geom type="box" size="0.01 0.03 0.005"/>
      <geom type="mesh" mesh="rod_turned" pos="0.01 0 -0.01" euler="30 -60 20"/>
      <body name="a_prox" pos="0 0.015 0.01">
        <joint name="a1" axis="0 1 0" range="0 90"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.005"/>
        <body name="a_dist" pos="0 0 0.03">
          <joint name="a2" axis="0 1 0" range="0 90"/>
          <geom type="mesh" mesh="rod" pos="0 0 0.002" euler="0 -90 0"/>
        </body>
      </body>
      <body name="b_prox" pos="0 -0.015 0.01">
        <joint name="b1" axis="0 1 0" range="0 90"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.005"/>
        <body name="b_dist" pos="0 0 0.03">
          <joint name="b2" axis="0 1 0" range="0 90"/>
          <geom type="mesh" mesh="rod_long" euler="0 -90 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
