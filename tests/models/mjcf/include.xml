<mujoco model="include">
  <!-- <include> of a file that brings its own defaults and bodies; orientations in the
       included file follow the including file's compiler settings -->
  <compiler angle="radian" eulerseq="YXZ"/>
  <include file="parts/include_defaults.xml"/>
  <worldbody>
    <body name="root" pos="0 0 0.05" euler="0.4 0.1 -0.2">
      <geom type="box" size="0.02 0.02 0.01"/>
      <include file="parts/include_finger.xml"/>
    </body>
  </worldbody>
</mujoco>
