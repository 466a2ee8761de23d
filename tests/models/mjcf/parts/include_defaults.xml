<mujoco>
  <default>
    <default class="inc">
      <joint axis="0 1 0" range="-0.2 1.3"/>
      <geom type="capsule" size="0.004 0.012" pos="0 0 0.012"/>
    </default>
  </default>
</mujoco>
