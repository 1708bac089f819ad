<!--
  A test arm for the MJCF reader in radians, with eulerseq XYZ (fixed axes), an explicit
  class "main", axisangle and fullinertia; the moving joints form one chain (no tip needed).
-->
<mujoco model="radian">
  <compiler angle="radian" eulerseq="XYZ"/>
  <default class="main">
    <joint damping="0.05"/>
  </default>
  <worldbody>
    <body name="a" pos="0 0 0.5" euler="0.3 -0.2 0.5">
      <inertial pos="0 0 0.1" mass="1" diaginertia="0.01 0.012 0.008" axisangle="0 0 1 0.7"/>
      <joint name="ja" axis="1 0 0" range="-1 1"/>
      <body name="b" pos="0 0 0.3" euler="0.1 0.2 0.3">
        <inertial pos="0.05 0 0.1" mass="0.8" fullinertia="0.01 0.011 0.009 0.001 0 -0.0005"/>
        <joint name="jb" axis="0 1 0" range="-2 2"/>
        <body name="c" pos="0 0.1 0.3" axisangle="1 0 0 0.4">
          <inertial pos="0 0 0.05" mass="0.5" diaginertia="0.003 0.003 0.002"/>
          <joint name="jc" axis="0 0 1"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
