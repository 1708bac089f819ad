<!-- Default classes for classes.xml (read through its <include>). -->
<mujoco>
  <default>
    <joint damping="0.1" armature="0.01"/>
    <default class="arm">
      <joint axis="0 0 1" armature="0.02"/>
      <default class="wrist">
        <joint axis="0 1 0" armature="0.05" range="-90 90"/>
        <position kp="50" kv="5" forcerange="-20 20"/>
      </default>
      <default class="rail">
        <joint type="slide" axis="1 0 0" damping="2" armature="0.2" range="-0.1 0.1"/>
        <general gear="3" forcerange="-5 5"/>
      </default>
    </default>
  </default>
</mujoco>
