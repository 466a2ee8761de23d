<mujoco model="sneaky">
  <include file="../../../../../../etc/hostname"/>
  <worldbody><body name="palm"/></worldbody>
</mujoco>
