<!-- Generated from betty.yaml by betty_description/mjcf.py: do not edit. -->
<mujoco model="betty">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 -9.81 0" integrator="implicitfast"/>
  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2" density="0"/>
    </default>
    <default class="collision">
      <geom contype="1" conaffinity="1" group="3" density="0" rgba="0.8 0.3 0.3 0.5"/>
    </default>
    <default class="pen">
      <geom contype="1" conaffinity="1" group="2" condim="3"/>
    </default>
    <default class="AX-12">
      <joint damping="0.2808988764044944" armature="0.004" frictionloss="0.01"/>
      <position kp="18.334649444186343" kv="0.2" forcerange="-1.5 1.5"/>
    </default>
    <default class="RX-64">
      <joint damping="0.7946026986506747" armature="0.02" frictionloss="0.03"/>
      <position kp="64.78242803612507" kv="1.5" forcerange="-5.3 5.3"/>
    </default>
  </default>
  <asset>
    <material name="torso" rgba="0.55 0.57 0.62 1"/>
    <material name="bracket" rgba="0.78 0.78 0.8 1" specular="0.5"/>
    <material name="servo" rgba="0.12 0.12 0.13 1"/>
    <material name="head" rgba="0.25 0.45 0.75 1"/>
    <material name="eye" rgba="0.95 0.95 0.95 1"/>
    <material name="pen" rgba="0.1 0.2 0.8 1"/>
    <material name="nib" rgba="0.05 0.05 0.05 1"/>
  </asset>
  <worldbody>
    <body name="torso">
      <geom name="torso_visual" type="box" pos="-0.03 -0.16 0" size="0.06 0.15 0.09" mass="1.5" material="torso" class="visual"/>
      <geom name="torso_collision" type="box" pos="-0.03 -0.16 0" size="0.06 0.15 0.09" class="collision"/>
      <geom name="stand_visual" type="cylinder" pos="-0.03 -0.41000000000000003 0" quat="0.7071067811865476 0.7071067811865476 0 0" size="0.03 0.1" material="servo" class="visual"/>
      <body name="neck" pos="0 0 0">
        <joint name="head_pan" axis="0 1 0" range="-1.4 1.4" class="AX-12"/>
        <geom name="neck_visual" type="cylinder" fromto="0 0 0 0 0.075 0" size="0.015" material="bracket" class="visual"/>
        <geom name="neck_tilt_servo" type="box" pos="0 0.06 0" size="0.016 0.025 0.02" mass="0.055" material="servo" class="visual"/>
        <body name="head_tilt_link" pos="0 0.12 0">
          <joint name="head_tilt" axis="0 0 1" range="-0.6 0.6" class="AX-12"/>
          <geom name="head_swing_servo" type="box" size="0.016 0.025 0.02" mass="0.055" material="servo" class="visual"/>
          <body name="head" pos="0 0 0">
            <joint name="head_swing" axis="1 0 0" range="-0.5 0.5" class="AX-12"/>
            <geom name="head_visual" type="box" pos="0 0.01 0" size="0.045 0.04 0.055" mass="0.1" material="head" class="visual"/>
            <geom name="head_collision" type="box" pos="0 0.01 0" size="0.045 0.04 0.055" class="collision"/>
            <geom name="eye_r" type="sphere" pos="0.045 0.025 0.025" size="0.012" material="eye" class="visual"/>
            <geom name="eye_l" type="sphere" pos="0.045 0.025 -0.025" size="0.012" material="eye" class="visual"/>
            <camera name="head_camera" pos="0.05 0.04 0" xyaxes="0 0 1 0 1 0" fovy="45.0" resolution="640 480"/>
            <body name="jaw" pos="0.03 -0.03 0">
              <joint name="mouth" axis="0 0 1" range="0 0.5" class="AX-12"/>
              <geom name="jaw_visual" type="box" pos="0.012 -0.008 0" size="0.012 0.006 0.03" mass="0.055" material="servo" class="visual"/>
            </body>
          </body>
        </body>
      </body>
      <body name="r_shoulder" pos="0.03 0 0.15" quat="1.0 0 0 0">
        <joint name="r_shoulder_frontal" axis="0 0 1" range="-2.6 1.2" class="RX-64"/>
        <geom name="r_shoulder_servo" type="box" size="0.0201 0.03055 0.0205" mass="0.145" material="servo" class="visual"/>
        <body name="r_upper_arm" pos="0 0 0" quat="0.7071067811865476 0.7071067811865475 0 0">
          <joint name="r_shoulder_lateral" axis="0 0 1" range="-0.5 1.6" class="RX-64"/>
          <geom name="r_upper_arm_visual" type="capsule" fromto="0 0 0 0.17 0 0" size="0.025" mass="0.05" material="bracket" class="visual"/>
          <geom name="r_upper_arm_collision" type="capsule" fromto="0 0 0 0.17 0 0" size="0.025" class="collision"/>
          <geom name="r_upper_arm_elbow_servo" type="box" pos="0.17 0 0" size="0.0201 0.03055 0.0205" mass="0.125" material="servo" class="visual"/>
          <body name="r_forearm" pos="0.17 0 0" quat="0.7071067811865476 0.7071067811865475 0 0">
            <joint name="r_elbow" axis="0 0 1" range="-2.3 0.1" class="RX-64"/>
            <geom name="r_forearm_visual" type="capsule" fromto="0 0 0 0.14 0 0" size="0.022" mass="0.04" material="bracket" class="visual"/>
            <geom name="r_forearm_collision" type="capsule" fromto="0 0 0 0.14 0 0" size="0.022" class="collision"/>
            <geom name="pen_shaft_visual" type="capsule" fromto="0.14 0 0 0.185 0 0" size="0.005" material="pen" class="visual"/>
            <geom name="pen_shaft" type="capsule" fromto="0.14 0 0 0.185 0 0" size="0.005" class="collision"/>
            <geom name="pen_nib_visual" type="cylinder" fromto="0.185 0 0 0.1995 0 0" size="0.0015" material="nib" class="visual"/>
            <geom name="pen" type="sphere" pos="0.1995 0 0" size="0.0005" mass="0.01" friction="0.2 0.005 0.0001" priority="1" material="nib" class="pen"/>
            <site name="r_hand" pos="0.2 0 0" size="0.004" rgba="1 0.2 0.2 1" group="5"/>
          </body>
        </body>
      </body>
      <body name="l_shoulder" pos="0.03 0 -0.15" quat="1.0 0 0 0">
        <joint name="l_shoulder_frontal" axis="0 0 1" range="-2.6 1.2" class="RX-64"/>
        <geom name="l_shoulder_servo" type="box" size="0.0201 0.03055 0.0205" mass="0.145" material="servo" class="visual"/>
        <body name="l_upper_arm" pos="0 0 0" quat="0.7071067811865476 0.7071067811865475 0 0">
          <joint name="l_shoulder_lateral" axis="0 0 1" range="-1.6 0.5" class="RX-64"/>
          <geom name="l_upper_arm_visual" type="capsule" fromto="0 0 0 0.17 0 0" size="0.025" mass="0.05" material="bracket" class="visual"/>
          <geom name="l_upper_arm_collision" type="capsule" fromto="0 0 0 0.17 0 0" size="0.025" class="collision"/>
          <geom name="l_upper_arm_elbow_servo" type="box" pos="0.17 0 0" size="0.0201 0.03055 0.0205" mass="0.125" material="servo" class="visual"/>
          <body name="l_forearm" pos="0.17 0 0" quat="0.7071067811865476 0.7071067811865475 0 0">
            <joint name="l_elbow" axis="0 0 1" range="-2.3 0.1" class="RX-64"/>
            <geom name="l_forearm_visual" type="capsule" fromto="0 0 0 0.17800000000000002 0 0" size="0.022" mass="0.04" material="bracket" class="visual"/>
            <geom name="l_forearm_collision" type="capsule" fromto="0 0 0 0.17800000000000002 0 0" size="0.022" class="collision"/>
            <site name="l_hand" pos="0.2 0 0" size="0.004" rgba="1 0.2 0.2 1" group="5"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="head_pan" joint="head_pan" ctrlrange="-1.4 1.4" class="AX-12"/>
    <position name="head_tilt" joint="head_tilt" ctrlrange="-0.6 0.6" class="AX-12"/>
    <position name="head_swing" joint="head_swing" ctrlrange="-0.5 0.5" class="AX-12"/>
    <position name="mouth" joint="mouth" ctrlrange="0 0.5" class="AX-12"/>
    <position name="r_shoulder_frontal" joint="r_shoulder_frontal" ctrlrange="-2.6 1.2" class="RX-64"/>
    <position name="r_shoulder_lateral" joint="r_shoulder_lateral" ctrlrange="-0.5 1.6" class="RX-64"/>
    <position name="r_elbow" joint="r_elbow" ctrlrange="-2.3 0.1" class="RX-64"/>
    <position name="l_shoulder_frontal" joint="l_shoulder_frontal" ctrlrange="-2.6 1.2" class="RX-64"/>
    <position name="l_shoulder_lateral" joint="l_shoulder_lateral" ctrlrange="-1.6 0.5" class="RX-64"/>
    <position name="l_elbow" joint="l_elbow" ctrlrange="-2.3 0.1" class="RX-64"/>
  </actuator>
  <sensor>
    <actuatorfrc name="head_pan_force" actuator="head_pan"/>
    <actuatorfrc name="head_tilt_force" actuator="head_tilt"/>
    <actuatorfrc name="head_swing_force" actuator="head_swing"/>
    <actuatorfrc name="mouth_force" actuator="mouth"/>
    <actuatorfrc name="r_shoulder_frontal_force" actuator="r_shoulder_frontal"/>
    <actuatorfrc name="r_shoulder_lateral_force" actuator="r_shoulder_lateral"/>
    <actuatorfrc name="r_elbow_force" actuator="r_elbow"/>
    <actuatorfrc name="l_shoulder_frontal_force" actuator="l_shoulder_frontal"/>
    <actuatorfrc name="l_shoulder_lateral_force" actuator="l_shoulder_lateral"/>
    <actuatorfrc name="l_elbow_force" actuator="l_elbow"/>
  </sensor>
  <keyframe>
    <key name="home" qpos="0 0 0 0 -1.5707963267948966 0 -1.5707963267948966 -1.5707963267948966 0 -1.5707963267948966" ctrl="0 0 0 0 -1.5707963267948966 0 -1.5707963267948966 -1.5707963267948966 0 -1.5707963267948966"/>
  </keyframe>
</mujoco>
