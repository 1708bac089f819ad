<!--
  A test arm for the MJCF reader (python/tests/test_mjcf_mujoco.py holds it against MuJoCo):
  angles in degrees (the compiler's default), eulerseq zyx, default classes from an include
  (nested, a childclass, class=), every orientation (a frame's euler, quat, axisangle, euler,
  xyaxes, zaxis), diaginertia with an orientation and fullinertia, a slide joint, joints at
  pos != 0, gears != 1, an off-chain branch with a joint, frictionloss.
-->
<mujoco model="classes">
  <compiler eulerseq="zyx" autolimits="true"/>
  <option gravity="0 0 -7.5" timestep="0.001" integrator="RK4"/>
  <include file="classes_defaults.xml"/>
  <worldbody>
    <frame pos="0.1 0 0.2" euler="0 0 30">
      <body name="base" childclass="arm">
        <inertial pos="0 0 0.05" mass="2" diaginertia="0.01 0.01 0.01"/>
        <geom type="box" size="0.1 0.1 0.05"/>
        <body name="l1" pos="0 0 0.1" quat="0.9 0.1 0.2 0.3">
          <inertial pos="0.01 0.02 0.1" quat="0.8 0.2 -0.1 0.3" mass="1.5" diaginertia="0.03 0.02 0.015"/>
          <joint name="j1" pos="0 0 0.02" damping="0.5" frictionloss="0.3" actuatorfrcrange="-15 15"/>
          <geom type="capsule" size="0.03" fromto="0 0 0 0 0 0.1"/>
          <body name="l2" pos="0.2 0 0.1" axisangle="1 1 0 40">
            <inertial pos="0.1 0 0" mass="1.2" fullinertia="0.02 0.03 0.025 0.001 -0.002 0.0015"/>
            <joint name="j2" class="wrist"/>
            <body name="l3" pos="0.25 0 0" euler="10 20 30">
              <inertial pos="0 0.05 0" euler="5 -10 15" mass="0.9" diaginertia="0.01 0.008 0.006"/>
              <joint name="j3" class="rail"/>
              <body name="side" pos="0 0.1 0" xyaxes="0 1 0 -1 0 0">
                <inertial pos="0 0 0.02" mass="0.3" diaginertia="0.001 0.001 0.001"/>
                <joint name="side_hinge" axis="1 0 0"/>
                <body name="side_tip" pos="0.05 0 0" zaxis="0 1 1">
                  <inertial pos="0.01 0 0" mass="0.2" diaginertia="0.0005 0.0004 0.0003"/>
                </body>
              </body>
              <body name="l4" pos="0 0 0.2" zaxis="1 0 1">
                <inertial pos="0 0 0.05" mass="0.6" diaginertia="0.004 0.004 0.002"/>
                <joint name="j4" pos="0.01 -0.02 0.03" axis="0.3 0.4 0.5"/>
                <frame pos="0 0 0.1" quat="0 0 0 1">
                  <body name="hand">
                    <inertial pos="0 0 0.02" mass="0.4" diaginertia="0.001 0.002 0.003"/>
                  </body>
                </frame>
              </body>
            </body>
          </body>
        </body>
      </body>
    </frame>
  </worldbody>
  <actuator>
    <motor name="m1" joint="j1" gear="2" forcerange="-10 10"/>
    <position name="p2" class="wrist" joint="j2"/>
    <position name="p3" class="rail" joint="j3" kp="30"/>
    <velocity name="v4" joint="j4" kv="2" forcerange="-3 4"/>
  </actuator>
</mujoco>
