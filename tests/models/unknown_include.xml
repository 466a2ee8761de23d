<mujoco model="broken">
  <include file="hands/not_there.xml"/>
  <worldbody><body name="palm"/></worldbody>
</mujoco>
