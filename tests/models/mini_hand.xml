<mujoco model="mini_hand">
  <!-- A four-digit hand for tests: index, middle and ring flex in y; the thumb swings about z.
       The ring finger's distal joint follows its proximal one (an equality constraint). -->
  <compiler angle="radian" autolimits="true"/>
  <default>
    <joint damping="0.1"/>
    <geom type="box" size="0.005 0.005 0.015"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0">
      <freejoint name="float"/>
      <geom name="palm" size="0.01 0.04 0.04" pos="0 0 0.04"/>
      <body name="l0" pos="0 0.02 0.08">
        <joint name="j0" axis="0 1 0" range="0 1.5"/>
        <geom pos="0 0 0.02" size="0.005 0.005 0.02"/>
        <body name="l1" pos="0 0 0.04">
          <joint name="j1" axis="0 1 0" range="0 1.5"/>
          <geom pos="0 0 0.015"/>
        </body>
      </body>
      <body name="l2" pos="0 0 0.08">
        <joint name="j2" axis="0 1 0" range="0 1.5"/>
        <geom pos="0 0 0.02" size="0.005 0.005 0.02"/>
        <body name="l3" pos="0 0 0.04">
          <joint name="j3" axis="0 1 0" range="0 1.5"/>
          <geom pos="0 0 0.015"/>
        </body>
      </body>
      <body name="l4" pos="0 -0.02 0.08">
        <joint name="j4" axis="0 1 0" range="0 1.5"/>
        <geom pos="0 0 0.02" size="0.005 0.005 0.02"/>
        <body name="l5" pos="0 0 0.04">
          <joint name="j5" axis="0 1 0" range="0 1.5"/>
          <geom pos="0 0 0.015"/>
        </body>
      </body>
      <body name="l6" pos="0 0.03 0.02">
        <joint name="j6" axis="0 0 1" range="-0.5 1.0"/>
        <geom pos="0 0.02 0" size="0.005 0.02 0.005"/>
        <body name="l7" pos="0 0.04 0">
          <joint name="j7" axis="0 0 1" range="0 1.5"/>
          <geom pos="0 0.015 0" size="0.005 0.015 0.005"/>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="j5" joint2="j4" polycoef="0 1 0 0 0"/>
  </equality>
</mujoco>
