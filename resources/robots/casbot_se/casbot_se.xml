<!--
  CASBOT SE humanoid, authored for tmp-rsl from the TMP paper's description (1.65 m, 46 kg, 18 DoF:
  6 per leg, 3 per arm). No vendor model is public: every dimension, mass, inertia, gain and limit
  below is an assumption, listed with its reason in README.md beside this file.

  Conventions: x forward, y left, z up. Joint order = actuator order = policy action order:
  left leg (hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll), right leg (same), then the
  6 arm joints (not actuated: held at 0 by stiff passive springs).
  The closed-chain (parallel-linkage) ankle is modelled as two serial revolute DoF, pitch then roll.
  Collision: 4 spheres per foot sole, 1 knee + 1 shin sphere per leg, 1 pelvis sphere (all spheres,
  which keep heightfield contact on mujoco_warp's cheap path). Touch-sensor sites measure contact.
-->
<mujoco model="casbot_se">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="pyramidal" iterations="10" ls_iterations="20">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <joint damping="0.5" armature="0.02" frictionloss="0.3"/>
    <geom contype="0" conaffinity="0" group="1" density="0" rgba="0.75 0.75 0.78 1"/>
    <site group="4" rgba="1 0 0 0.3"/>
    <default class="collision">
      <geom contype="1" conaffinity="0" group="3" condim="3" priority="1" friction="1.0 0.005 0.0001" rgba="0.9 0.3 0.3 0.5"/>
    </default>
    <default class="arm">
      <joint stiffness="200" damping="10" frictionloss="0" armature="0.01" springref="0"/>
    </default>
  </default>

  <worldbody>
    <body name="base_link" pos="0 0 1.12">
      <freejoint name="root"/>
      <!-- pelvis + torso + head as one rigid body; origin = IMU at the waist -->
      <inertial pos="0 0 0.15" mass="22.0" diaginertia="0.775 0.825 0.28"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <geom type="box" size="0.09 0.14 0.06" pos="0 0 -0.06"/>
      <geom type="box" size="0.10 0.16 0.20" pos="0 0 0.18"/>
      <geom type="sphere" size="0.085" pos="0 0 0.465" rgba="0.3 0.3 0.35 1"/>
      <geom name="pelvis_col" class="collision" type="sphere" size="0.11" pos="0 0 -0.05"/>
      <site name="pelvis_touch" type="sphere" size="0.125" pos="0 0 -0.05"/>

      <!-- ===================== left leg ===================== -->
      <body name="left_hip_yaw_link" pos="0 0.1 -0.215">
        <inertial pos="0 0 -0.03" mass="1.0" diaginertia="0.0015 0.0015 0.001"/>
        <joint name="left_hip_yaw" axis="0 0 1" range="-0.6 0.6" armature="0.012"/>
        <geom type="cylinder" size="0.04 0.03" pos="0 0 -0.03"/>
        <body name="left_hip_roll_link" pos="0 0 -0.06">
          <inertial pos="0 0 0" mass="1.2" diaginertia="0.0018 0.0018 0.0015"/>
          <joint name="left_hip_roll" axis="1 0 0" range="-0.4 0.45" armature="0.025"/>
          <geom type="box" size="0.05 0.04 0.04"/>
          <body name="left_thigh" pos="0 0 0">
            <inertial pos="0 0 -0.18" mass="3.5" diaginertia="0.055 0.055 0.006"/>
            <joint name="left_hip_pitch" axis="0 1 0" range="-1.8 1.2" armature="0.025"/>
            <geom type="capsule" size="0.055" fromto="0 0 -0.02 0 0 -0.37"/>
            <body name="left_shank" pos="0 0 -0.39">
              <inertial pos="0 0 -0.16" mass="2.5" diaginertia="0.038 0.038 0.003"/>
              <joint name="left_knee" axis="0 1 0" range="0 2.3" armature="0.035"/>
              <geom name="left_knee_col" class="collision" type="sphere" size="0.055" pos="0.02 0 0"/>
              <site name="left_knee_touch" type="sphere" size="0.07" pos="0.02 0 0"/>
              <geom name="left_shin_col" class="collision" type="sphere" size="0.045" pos="0.01 0 -0.2"/>
              <site name="left_shin_touch" type="sphere" size="0.06" pos="0.01 0 -0.2"/>
              <geom type="capsule" size="0.045" fromto="0 0 -0.02 0 0 -0.37"/>
              <body name="left_ankle_pitch_link" pos="0 0 -0.39">
                <inertial pos="0 0 0" mass="0.3" diaginertia="0.0002 0.0002 0.0002"/>
                <joint name="left_ankle_pitch" axis="0 1 0" range="-0.9 0.6" armature="0.012"/>
                <body name="left_foot" pos="0 0 0">
                  <inertial pos="0.02 0 -0.045" mass="1.0" diaginertia="0.0012 0.0045 0.005"/>
                  <joint name="left_ankle_roll" axis="1 0 0" range="-0.35 0.35" armature="0.008"/>
                  <geom type="box" size="0.115 0.045 0.02" pos="0.025 0 -0.05" rgba="0.3 0.3 0.35 1"/>
                  <geom name="left_foot_col0" class="collision" type="sphere" size="0.02" pos="0.13 0.035 -0.05"/>
                  <geom name="left_foot_col1" class="collision" type="sphere" size="0.02" pos="0.13 -0.035 -0.05"/>
                  <geom name="left_foot_col2" class="collision" type="sphere" size="0.02" pos="-0.08 0.035 -0.05"/>
                  <geom name="left_foot_col3" class="collision" type="sphere" size="0.02" pos="-0.08 -0.035 -0.05"/>
                  <site name="left_foot_touch" type="box" size="0.16 0.065 0.03" pos="0.025 0 -0.06"/>
                  <site name="left_sole" pos="0.025 0 -0.07" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ===================== right leg (mirror of the left) ===================== -->
      <body name="right_hip_yaw_link" pos="0 -0.1 -0.215">
        <inertial pos="0 0 -0.03" mass="1.0" diaginertia="0.0015 0.0015 0.001"/>
        <joint name="right_hip_yaw" axis="0 0 1" range="-0.6 0.6" armature="0.012"/>
        <geom type="cylinder" size="0.04 0.03" pos="0 0 -0.03"/>
        <body name="right_hip_roll_link" pos="0 0 -0.06">
          <inertial pos="0 0 0" mass="1.2" diaginertia="0.0018 0.0018 0.0015"/>
          <joint name="right_hip_roll" axis="1 0 0" range="-0.45 0.4" armature="0.025"/>
          <geom type="box" size="0.05 0.04 0.04"/>
          <body name="right_thigh" pos="0 0 0">
            <inertial pos="0 0 -0.18" mass="3.5" diaginertia="0.055 0.055 0.006"/>
            <joint name="right_hip_pitch" axis="0 1 0" range="-1.8 1.2" armature="0.025"/>
            <geom type="capsule" size="0.055" fromto="0 0 -0.02 0 0 -0.37"/>
            <body name="right_shank" pos="0 0 -0.39">
              <inertial pos="0 0 -0.16" mass="2.5" diaginertia="0.038 0.038 0.003"/>
              <joint name="right_knee" axis="0 1 0" range="0 2.3" armature="0.035"/>
              <geom name="right_knee_col" class="collision" type="sphere" size="0.055" pos="0.02 0 0"/>
              <site name="right_knee_touch" type="sphere" size="0.07" pos="0.02 0 0"/>
              <geom name="right_shin_col" class="collision" type="sphere" size="0.045" pos="0.01 0 -0.2"/>
              <site name="right_shin_touch" type="sphere" size="0.06" pos="0.01 0 -0.2"/>
              <geom type="capsule" size="0.045" fromto="0 0 -0.02 0 0 -0.37"/>
              <body name="right_ankle_pitch_link" pos="0 0 -0.39">
                <inertial pos="0 0 0" mass="0.3" diaginertia="0.0002 0.0002 0.0002"/>
                <joint name="right_ankle_pitch" axis="0 1 0" range="-0.9 0.6" armature="0.012"/>
                <body name="right_foot" pos="0 0 0">
                  <inertial pos="0.02 0 -0.045" mass="1.0" diaginertia="0.0012 0.0045 0.005"/>
                  <joint name="right_ankle_roll" axis="1 0 0" range="-0.35 0.35" armature="0.008"/>
                  <geom type="box" size="0.115 0.045 0.02" pos="0.025 0 -0.05" rgba="0.3 0.3 0.35 1"/>
                  <geom name="right_foot_col0" class="collision" type="sphere" size="0.02" pos="0.13 0.035 -0.05"/>
                  <geom name="right_foot_col1" class="collision" type="sphere" size="0.02" pos="0.13 -0.035 -0.05"/>
                  <geom name="right_foot_col2" class="collision" type="sphere" size="0.02" pos="-0.08 0.035 -0.05"/>
                  <geom name="right_foot_col3" class="collision" type="sphere" size="0.02" pos="-0.08 -0.035 -0.05"/>
                  <site name="right_foot_touch" type="box" size="0.16 0.065 0.03" pos="0.025 0 -0.06"/>
                  <site name="right_sole" pos="0.025 0 -0.07" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ===================== arms (3 DoF each, held by passive springs) ===================== -->
      <body name="left_upper_arm" pos="0 0.2 0.33">
        <inertial pos="0 0.02 -0.12" mass="1.4" diaginertia="0.008 0.008 0.0012"/>
        <joint name="left_shoulder_pitch" class="arm" axis="0 1 0" range="-2.5 2.5"/>
        <joint name="left_shoulder_roll" class="arm" axis="1 0 0" range="-0.3 2.0"/>
        <geom type="capsule" size="0.04" fromto="0 0.02 0 0 0.02 -0.24"/>
        <body name="left_forearm" pos="0 0.02 -0.25">
          <inertial pos="0 0 -0.12" mass="1.1" diaginertia="0.006 0.006 0.0008"/>
          <joint name="left_elbow" class="arm" axis="0 1 0" range="-2.0 0.2"/>
          <geom type="capsule" size="0.035" fromto="0 0 0 0 0 -0.24"/>
        </body>
      </body>
      <body name="right_upper_arm" pos="0 -0.2 0.33">
        <inertial pos="0 -0.02 -0.12" mass="1.4" diaginertia="0.008 0.008 0.0012"/>
        <joint name="right_shoulder_pitch" class="arm" axis="0 1 0" range="-2.5 2.5"/>
        <joint name="right_shoulder_roll" class="arm" axis="1 0 0" range="-2.0 0.3"/>
        <geom type="capsule" size="0.04" fromto="0 -0.02 0 0 -0.02 -0.24"/>
        <body name="right_forearm" pos="0 -0.02 -0.25">
          <inertial pos="0 0 -0.12" mass="1.1" diaginertia="0.006 0.006 0.0008"/>
          <joint name="right_elbow" class="arm" axis="0 1 0" range="-2.0 0.2"/>
          <geom type="capsule" size="0.035" fromto="0 0 0 0 0 -0.24"/>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- PD position servos: torque = kp (q* - q) - kd qdot, clipped to forcerange. kp = gainprm[0] =
       -biasprm[1], kd = -biasprm[2]; domain randomization rescales these per world. The values are
       envs.robots.actuators.derived_actuators(casbot_se_cfg()) (kp = armature (2 pi 10 Hz)^2, kd = 2 x 2 x armature
       x 2 pi 10 Hz; the leg joints' armature is the drive's reflected inertia); the env writes its
       configured table (cfg.control) over them when it builds the model. -->
  <actuator>
    <position name="left_hip_yaw" joint="left_hip_yaw" kp="47.37" kv="3.016" forcerange="-80 80"/>
    <position name="left_hip_roll" joint="left_hip_roll" kp="98.70" kv="6.283" forcerange="-160 160"/>
    <position name="left_hip_pitch" joint="left_hip_pitch" kp="98.70" kv="6.283" forcerange="-160 160"/>
    <position name="left_knee" joint="left_knee" kp="138.17" kv="8.796" forcerange="-200 200"/>
    <position name="left_ankle_pitch" joint="left_ankle_pitch" kp="47.37" kv="3.016" forcerange="-100 100"/>
    <position name="left_ankle_roll" joint="left_ankle_roll" kp="31.58" kv="2.011" forcerange="-40 40"/>
    <position name="right_hip_yaw" joint="right_hip_yaw" kp="47.37" kv="3.016" forcerange="-80 80"/>
    <position name="right_hip_roll" joint="right_hip_roll" kp="98.70" kv="6.283" forcerange="-160 160"/>
    <position name="right_hip_pitch" joint="right_hip_pitch" kp="98.70" kv="6.283" forcerange="-160 160"/>
    <position name="right_knee" joint="right_knee" kp="138.17" kv="8.796" forcerange="-200 200"/>
    <position name="right_ankle_pitch" joint="right_ankle_pitch" kp="47.37" kv="3.016" forcerange="-100 100"/>
    <position name="right_ankle_roll" joint="right_ankle_roll" kp="31.58" kv="2.011" forcerange="-40 40"/>
  </actuator>

  <sensor>
    <touch name="left_foot_touch" site="left_foot_touch"/>
    <touch name="right_foot_touch" site="right_foot_touch"/>
    <touch name="pelvis_touch" site="pelvis_touch"/>
    <touch name="left_knee_touch" site="left_knee_touch"/>
    <touch name="right_knee_touch" site="right_knee_touch"/>
    <touch name="left_shin_touch" site="left_shin_touch"/>
    <touch name="right_shin_touch" site="right_shin_touch"/>
  </sensor>

  <keyframe>
    <!-- default standing pose: slight knee bend, feet flat (hip -0.25, knee 0.5, ankle -0.25) -->
    <key name="stand" qpos="0 0 1.105 1 0 0 0
      0 0 -0.25 0.5 -0.25 0
      0 0 -0.25 0.5 -0.25 0
      0 0 0 0 0 0"
      ctrl="0 0 -0.25 0.5 -0.25 0 0 0 -0.25 0.5 -0.25 0"/>
  </keyframe>
</mujoco>
