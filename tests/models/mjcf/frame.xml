<mujoco model="frame">
  <!-- <frame> elements with their own orientation, around bodies and sites, with <default>
       classes (childclass, nested classes) and euler angles in the zxy order -->
  <compiler angle="degree" eulerseq="zxy"/>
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
    <body name="palm" pos="0 0 0.1" euler="90 0 30">
      <geom type="box" size="0.03 0.01 0.04"/>
      <frame name="knuckles" pos="0 0 0.04" euler="10 -15 5">
        <body name="f_base" childclass="finger" pos="0.01 0 0">
          <joint name="f_abd" class="abduct"/>
          <geom/>
          <frame pos="0 0.002 0.02" axisangle="1 0 0 12">
            <body name="f_prox">
              <joint name="f_flex"/>
              <geom pos="0 0 0.01"/>
              <frame euler="0 20 0" pos="0 0 0.02">
                <site name="f_tip"/>
              </frame>
            </body>
          </frame>
        </body>
        <body name="g_base" pos="-0.01 0 0" euler="0 0 -25">
          <joint name="g_flex"/>
          <geom pos="0 0 0.01"/>
          <body name="g_tip" pos="0 0 0.025" childclass="finger">
            <joint name="g_dist"/>
            <geom pos="0 0 0.01"/>
          </body>
        </body>
      </frame>
    </body>
  </worldbody>
</mujoco>
