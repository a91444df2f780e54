<!--
  GhostDog: a spined quadruped modelled on the EPFL BioRob "GhostDog" shipped with Webots.

  Frames: MuJoCo z-up, x forward, y left (Webots is y-up).
  Legs: LF (left front), LH (left hind), RH (right hind), RF (right front).
  Hips are position servos about the lateral axis (axis 0 -1 0, so a positive angle swings the foot
  forward); knees are passive springs (25 N m/rad, 0.1 N m s/rad) about a 0.7 rad rest angle.

  Knee bend direction, chosen like a dog: front knees point backward (elbows), hind knees point
  forward (stifles). With hips at their offsets this puts the crossing of the two trot diagonals
  under the centre of mass, and the hind feet trail their knees, so ground friction during the
  forward swing folds the hind knee (the foot slides) while during the backward sweep it straightens
  it (the foot grips): the GhostDog bound and the 1 Hz trot both walk forward. In a sweep over servo
  gains, friction and hip height, no other combination kept both gaits upright and moving forward.

  The femurs splay outward by 30 degrees (feet 0.19 m off the midline instead of 0.12 m): with feet
  under the hips the robot rolled over within a second of a 1 Hz trot, whose diagonal stance lasts
  0.5 s against a 0.17 s tipping time constant.
-->
<mujoco model="ghostdog">
  <compiler angle="radian" autolimits="true"/>

  <!-- implicitfast integrates servo and joint damping implicitly, so 2 ms stays stable with stiff hips. -->
  <option timestep="0.002" integrator="implicitfast"/>

  <visual>
    <!-- No shadows keeps headless rendering cheap. -->
    <quality shadowsize="0"/>
    <global offwidth="640" offheight="480"/>
  </visual>

  <asset>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.25 0.3 0.35" rgb2="0.4 0.45 0.5"
             width="512" height="512" mark="edge" markrgb="0.6 0.6 0.6"/>
    <material name="floor" texture="checker" texrepeat="20 20"/>
    <material name="body" rgba="0.85 0.85 0.9 1"/>
    <material name="leg" rgba="0.3 0.3 0.35 1"/>
    <material name="foot" rgba="0.8 0.3 0.2 1"/>
  </asset>

  <default>
    <!-- Robot geoms (contype 2) touch only the floor (conaffinity 2), never each other.
         A 10 ms contact time constant keeps feet from sinking in during the bound's landings. -->
    <geom contype="2" conaffinity="0" friction="1.0 0.02 0.001" solref="0.01 1"/>
    <default class="leg_link">
      <!-- Links do not collide: only the body and the feet meet the floor. -->
      <geom type="capsule" size="0.015" mass="0.2" contype="0" conaffinity="0" material="leg"/>
    </default>
    <default class="foot">
      <!-- Rubber-like feet grip a little more than the floor's default. -->
      <geom type="sphere" size="0.04" mass="0.01" friction="1.2 0.02 0.001" material="foot"/>
      <!-- The touch site is slightly larger than the foot so it encloses the foot's contacts. -->
      <site type="sphere" size="0.045" rgba="1 1 0 0"/>
    </default>
    <default class="hip">
      <joint type="hinge" axis="0 -1 0" range="-1.5707963 1.5707963" damping="1.5" armature="0.01"/>
      <position kp="100" kv="2" ctrlrange="-1.5707963 1.5707963" forcerange="-100 100"/>
    </default>
    <default class="knee">
      <!-- The lower limit keeps the knee off the straight, singular pose; the upper stops the tibia
           folding through the femur. -->
      <joint type="hinge" range="0.3 2.5" stiffness="25" springref="0.7" damping="0.1" armature="0.001"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="1" conaffinity="2"/>

    <body name="torso" pos="0 0 0.3083">
      <freejoint name="root"/>
      <camera name="track" mode="trackcom" pos="0.2 -1.6 0.4" xyaxes="1 0 0 0 0.25 1"/>
      <!-- Front body: 0.3 x 0.2 x 0.1 m at 700 kg/m^3 = 4.2 kg. -->
      <geom name="torso" type="box" size="0.15 0.1 0.05" density="700" material="body"/>
      <!-- Head and neck as one rigid capsule, ahead of and above the front body. -->
      <geom name="head" type="capsule" fromto="0.14 0 0.04 0.26 0 0.12" size="0.05" mass="1.4" material="body"/>
      <site name="torso" size="0.01" rgba="0 0 0 0"/>
      <!-- Touch sites a little larger than the body geoms: a body-floor contact is then read off
           a sensor MuJoCo fills during mj_step, instead of a Python scan of the contact list. -->
      <site name="torso_touch" type="box" size="0.155 0.105 0.055" rgba="0 0 0 0"/>
      <site name="head_touch" type="capsule" fromto="0.14 0 0.04 0.26 0 0.12" size="0.055" rgba="0 0 0 0"/>
      <body name="LF_femur" pos="0.08 0.12 -0.04">
        <joint name="LF_hip" class="hip"/>
        <geom name="LF_femur" class="leg_link" fromto="0 0 0 0 0.07 -0.12124"/>
        <body name="LF_tibia" pos="0 0.07 -0.12124">
          <joint name="LF_knee" class="knee" axis="0 -1 0"/>
          <geom name="LF_tibia" class="leg_link" fromto="0 0 0 0 0 -0.14"/>
          <geom name="LF_foot" class="foot" pos="0 0 -0.14"/>
          <site name="LF_foot" class="foot" pos="0 0 -0.14"/>
        </body>
      </body>
      <body name="RF_femur" pos="0.08 -0.12 -0.04">
        <joint name="RF_hip" class="hip"/>
        <geom name="RF_femur" class="leg_link" fromto="0 0 0 0 -0.07 -0.12124"/>
        <body name="RF_tibia" pos="0 -0.07 -0.12124">
          <joint name="RF_knee" class="knee" axis="0 -1 0"/>
          <geom name="RF_tibia" class="leg_link" fromto="0 0 0 0 0 -0.14"/>
          <geom name="RF_foot" class="foot" pos="0 0 -0.14"/>
          <site name="RF_foot" class="foot" pos="0 0 -0.14"/>
        </body>
      </body>

      <body name="pelvis" pos="-0.18 0 0">
        <joint name="spine" type="hinge" axis="0 0 1" range="-0.6 0.6" damping="1.0" armature="0.01"/>
        <geom name="pelvis" type="box" pos="-0.13 0 0" size="0.1 0.1 0.05" mass="4" material="body"/>
        <site name="pelvis_touch" type="box" pos="-0.13 0 0" size="0.105 0.105 0.055" rgba="0 0 0 0"/>
        <body name="LH_femur" pos="-0.16 0.12 -0.04">
          <joint name="LH_hip" class="hip"/>
          <geom name="LH_femur" class="leg_link" fromto="0 0 0 0 0.07 -0.12124"/>
          <body name="LH_tibia" pos="0 0.07 -0.12124">
            <joint name="LH_knee" class="knee" axis="0 1 0"/>
            <geom name="LH_tibia" class="leg_link" fromto="0 0 0 0 0 -0.14"/>
            <geom name="LH_foot" class="foot" pos="0 0 -0.14"/>
            <site name="LH_foot" class="foot" pos="0 0 -0.14"/>
          </body>
        </body>
        <body name="RH_femur" pos="-0.16 -0.12 -0.04">
          <joint name="RH_hip" class="hip"/>
          <geom name="RH_femur" class="leg_link" fromto="0 0 0 0 -0.07 -0.12124"/>
          <body name="RH_tibia" pos="0 -0.07 -0.12124">
            <joint name="RH_knee" class="knee" axis="0 1 0"/>
            <geom name="RH_tibia" class="leg_link" fromto="0 0 0 0 0 -0.14"/>
            <geom name="RH_foot" class="foot" pos="0 0 -0.14"/>
            <site name="RH_foot" class="foot" pos="0 0 -0.14"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="LF_hip" joint="LF_hip" class="hip"/>
    <position name="LH_hip" joint="LH_hip" class="hip"/>
    <position name="RH_hip" joint="RH_hip" class="hip"/>
    <position name="RF_hip" joint="RF_hip" class="hip"/>
    <position name="spine" joint="spine" kp="60" kv="2" ctrlrange="-0.6 0.6" forcerange="-100 100"/>
  </actuator>

  <sensor>
    <touch name="LF_foot_touch" site="LF_foot"/>
    <touch name="LH_foot_touch" site="LH_foot"/>
    <touch name="RH_foot_touch" site="RH_foot"/>
    <touch name="RF_foot_touch" site="RF_foot"/>
    <touch name="torso_touch" site="torso_touch"/>
    <touch name="head_touch" site="head_touch"/>
    <touch name="pelvis_touch" site="pelvis_touch"/>
    <!-- Servo torque and speed at every physics step, for the mechanical energy: mujoco.rollout
         runs a control step's substeps in C and hands back only sensordata, one row a substep. -->
    <actuatorfrc name="LF_hip_torque" actuator="LF_hip"/>
    <actuatorfrc name="LH_hip_torque" actuator="LH_hip"/>
    <actuatorfrc name="RH_hip_torque" actuator="RH_hip"/>
    <actuatorfrc name="RF_hip_torque" actuator="RF_hip"/>
    <actuatorfrc name="spine_torque" actuator="spine"/>
    <actuatorvel name="LF_hip_speed" actuator="LF_hip"/>
    <actuatorvel name="LH_hip_speed" actuator="LH_hip"/>
    <actuatorvel name="RH_hip_speed" actuator="RH_hip"/>
    <actuatorvel name="RF_hip_speed" actuator="RF_hip"/>
    <actuatorvel name="spine_speed" actuator="spine"/>
  </sensor>

  <keyframe>
    <!-- Feet just touching the floor, hips at 0, knees at their 0.7 rad rest angle.
         qpos order: root (7), LF hip/knee, RF hip/knee, spine, LH hip/knee, RH hip/knee. -->
    <key name="stand" qpos="0 0 0.3083 1 0 0 0  0 0.7  0 0.7  0  0 0.7  0 0.7"/>
  </keyframe>
</mujoco>
