<mujoco model="defaults">
  <!-- <default> classes: childclass, nested classes, joint axis, pos and range from a class,
       ranges in degrees -->
  <compiler angle="degree"/>
  <default>
    <joint axis="0 1 0" range="-10 60"/>
    <geom type="capsule" size="0.005 0.01"/>
    <default class="finger">
      <joint axis="1 0 0.2" pos="0 0 0.002" range="0 85"/>
      <site size="0.002"/>
      <default class="abduct">
        <joint axis="0 0 1" range="-20 20"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="palm" pos="0 0 0.1" quat="0.7 0.7 0 0.1">
      <geom type="box" size="0.03 0.01 0.04"/>
      <body name="f_base" childclass="finger" pos="0.01 0 0.04" quat="0.9 0 0.1 0">
        <joint name="f_abd" class="abduct"/>
        <geom/>
        <body name="f_prox" pos="0 0.002 0.02">
          <joint name="f_flex"/>
          <geom pos="0 0 0.01"/>
          <site name="f_tip" pos="0 0 0.02"/>
        </body>
      </body>
      <body name="g_base" pos="-0.01 0 0.04" euler="0 0 -25">
        <joint name="g_flex"/>
        <geom pos="0 0 0.01"/>
        <body name="g_tip" pos="0 0 0.025" childclass="finger">
          <joint name="g_dist"/>
          <geom pos="0 0 0.01"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
