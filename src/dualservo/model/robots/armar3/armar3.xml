<!--
  An ARMAR-III-like humanoid, written for dualservo from the kinematic facts in
  shared/reference/armar3-kinematics.md (numbers only; no model files copied).

  This one file is the single source of truth for the robot: the simulator
  (MuJoCo) and the controller's nominal model (Pinocchio) both load it.

  Frame: the reference's Simox frame (x right, y forward, z up) is rotated once,
  here, so that X is forward, Y left, Z up: (x, y, z)_simox -> (y, -x, z)_here.
  Every body frame is parallel to the platform frame at zero joint angles, so a
  body's pos is simply its joint point minus its parent's joint point.
  Units: metres, degrees (joint ranges), kilograms.

  The hip and head carry gravcomp="1": their drives are stiff and balanced, so
  the cameras do not sag; the arms' sag is part of the reality gap (sim/gap.py).

  Collision bits: robot geoms contype=2 conaffinity=1, world geoms contype=1
  conaffinity=3, so the robot touches the world but never itself.
-->
<mujoco model="armar3">
  <compiler angle="degree" autolimits="true" inertiafromgeom="true"/>

  <default>
    <geom contype="2" conaffinity="1" friction="1 0.005 0.0001" rgba="0.82 0.83 0.85 1"/>
    <joint limited="true"/>
    <position ctrllimited="false"/>
    <default class="joint_dark">
      <geom rgba="0.22 0.23 0.26 1"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" mass="0"/>
    </default>
    <default class="platform">
      <joint limited="false" damping="50"/>
    </default>
    <default class="hip">
      <joint armature="1.0" damping="20"/>
    </default>
    <default class="arm">
      <joint armature="0.05" damping="1.0"/>
    </default>
    <default class="head">
      <joint armature="0.01" damping="0.2"/>
    </default>
    <default class="finger">
      <joint armature="0.002" damping="0.05"/>
      <geom friction="1.2 0.01 0.0001" condim="4" rgba="0.30 0.31 0.34 1"/>
    </default>
    <default class="marker">
      <geom contype="0" conaffinity="0" mass="0" rgba="1 0 0 1"/>
    </default>
  </default>

  <worldbody>
    <!-- Holonomic platform: x, y in the world plane and yaw. -->
    <body name="platform">
      <joint name="platform_x" class="platform" type="slide" axis="1 0 0"/>
      <joint name="platform_y" class="platform" type="slide" axis="0 1 0"/>
      <joint name="platform_yaw" class="platform" type="hinge" axis="0 0 1"/>
      <geom name="platform_base" type="cylinder" pos="0 0 0.36" size="0.32 0.31" mass="150" rgba="0.35 0.36 0.40 1"/>
      <geom class="visual" type="cylinder" pos="0 0 0.70" size="0.30 0.03" rgba="0.75 0.76 0.78 1"/>
      <geom class="visual" type="cylinder" pos="0.158 0 0.78" size="0.12 0.07" rgba="0.75 0.76 0.78 1"/>
      <geom class="visual" type="cylinder" pos="0.2 0.2 0.06" zaxis="0 1 0" size="0.06 0.03" rgba="0.1 0.1 0.1 1"/>
      <geom class="visual" type="cylinder" pos="0.2 -0.2 0.06" zaxis="0 1 0" size="0.06 0.03" rgba="0.1 0.1 0.1 1"/>
      <geom class="visual" type="cylinder" pos="-0.25 0 0.06" zaxis="0 1 0" size="0.06 0.03" rgba="0.1 0.1 0.1 1"/>

      <!-- Hip: a spherical joint as pitch, roll, yaw about one point. -->
      <body name="hip_pitch_link" pos="0.158 0 0.890" gravcomp="1">
        <joint name="hip_pitch" class="hip" axis="0 -1 0" range="-45 45"/>
        <geom class="joint_dark" type="sphere" size="0.08" mass="10"/>
        <body name="hip_roll_link" gravcomp="1">
          <joint name="hip_roll" class="hip" axis="1 0 0" range="-45 45"/>
          <inertial pos="0 0 0" mass="10" diaginertia="0.05 0.05 0.05"/>
          <body name="torso" gravcomp="1">
            <joint name="hip_yaw" class="hip" axis="0 0 1" range="-45 45"/>
            <geom name="abdomen" type="capsule" fromto="0 0 0.05 -0.02 0 0.25" size="0.09" mass="4"/>
            <geom name="chest" type="box" pos="-0.04 0 0.37" size="0.11 0.16 0.13" mass="11.4"/>
            <geom class="visual" type="box" pos="0.072 0 0.36" size="0.003 0.10 0.08" rgba="0.30 0.31 0.34 1"/>
            <geom class="visual" type="capsule" fromto="-0.035 -0.2 0.485 -0.035 0.2 0.485" size="0.05"/>

            <!-- Right arm. -->
            <body name="shoulder_1_r" pos="-0.035 -0.232 0.485">
              <joint name="shoulder_1_r" class="arm" axis="0 1 0" range="-106.9 80"/>
              <geom class="joint_dark" type="sphere" size="0.06" mass="3.65"/>
              <body name="shoulder_2_r">
                <joint name="shoulder_2_r" class="arm" axis="-1 0 0" range="-13.9 94.6"/>
                <inertial pos="0 0 0" mass="2.5" diaginertia="0.005 0.005 0.005"/>
                <body name="upper_arm_r">
                  <joint name="upper_arm_r" class="arm" axis="0 0.259 0.966" range="-108.1 73.9"/>
                  <geom name="upper_arm_r" type="capsule" fromto="0.003 -0.012 -0.045 0.017 -0.068 -0.255" size="0.045" mass="1.56"/>
                  <body name="elbow_r" pos="0.020 -0.0802 -0.2994">
                    <joint name="elbow_r" class="arm" axis="0 -0.966 0.259" range="-114.6 55"/>
                    <geom class="joint_dark" type="cylinder" fromto="0 0.045 -0.012 0 -0.045 0.012" size="0.045" mass="1.16"/>
                    <body name="forearm_r" pos="0 -0.0073 0.0019">
                      <joint name="forearm_r" class="arm" axis="-1 0 0" range="-69.7 108.3"/>
                      <geom name="forearm_r" type="capsule" fromto="0.05 0 0 0.2 0 0" size="0.038" mass="2.27"/>
                      <body name="wrist_r" pos="0.24 0 0">
                        <joint name="wrist_1_r" class="arm" axis="0 -0.259 -0.966" range="-29.2 29.9"/>
                        <geom class="joint_dark" type="sphere" size="0.032" mass="0.3"/>
                        <body name="hand_r">
                          <joint name="wrist_2_r" class="arm" axis="0 0.966 -0.259" range="-30.9 50.9"/>
                          <site name="ft_r" pos="0 0 0" size="0.005"/>
                          <site name="tcp_r" pos="0.13 0 0" size="0.006" rgba="1 1 0 0"/>
                          <site name="marker_r" pos="0.085 0 0.057" size="0.004" rgba="1 1 1 0"/>
                          <geom name="palm_r" type="box" pos="0.055 0 0" size="0.04 0.038 0.028" mass="0.5"/>
                          <geom class="visual" type="cylinder" fromto="0.085 0 0.028 0.085 0 0.048" size="0.004" rgba="0.2 0.2 0.2 1"/>
                          <geom name="marker_r" class="marker" type="sphere" pos="0.085 0 0.057" size="0.01"/>
                          <site name="marker_b_r" pos="0.015 0.04 0.057" size="0.004" rgba="1 1 1 0"/>
                          <geom class="visual" type="cylinder" fromto="0.015 0.04 0.028 0.015 0.04 0.048" size="0.004" rgba="0.2 0.2 0.2 1"/>
                          <geom name="marker_b_r" class="marker" type="sphere" pos="0.015 0.04 0.057" size="0.01" rgba="0 0.85 0.85 1"/>
                          <site name="marker_c_r" pos="0.015 -0.04 0.057" size="0.004" rgba="1 1 1 0"/>
                          <geom class="visual" type="cylinder" fromto="0.015 -0.04 0.028 0.015 -0.04 0.048" size="0.004" rgba="0.2 0.2 0.2 1"/>
                          <geom name="marker_c_r" class="marker" type="sphere" pos="0.015 -0.04 0.057" size="0.01" rgba="0.85 0 0.85 1"/>
                          <body name="finger_a_r" pos="0.095 0.02 0.03">
                            <joint name="finger_a1_r" class="finger" axis="0 1 0" range="-35 95"/>
                            <geom class="finger" type="box" pos="0.025 0 0" size="0.025 0.011 0.008" mass="0.03"/>
                            <body name="finger_a2_r" pos="0.05 0 0">
                              <joint name="finger_a2_r" class="finger" axis="0 1 0" range="0 90"/>
                              <geom class="finger" type="box" pos="0.018 0 0" size="0.018 0.011 0.007" mass="0.02"/>
                            </body>
                          </body>
                          <body name="finger_b_r" pos="0.095 -0.02 0.03">
                            <joint name="finger_b1_r" class="finger" axis="0 1 0" range="-35 95"/>
                            <geom class="finger" type="box" pos="0.025 0 0" size="0.025 0.011 0.008" mass="0.03"/>
                            <body name="finger_b2_r" pos="0.05 0 0">
                              <joint name="finger_b2_r" class="finger" axis="0 1 0" range="0 90"/>
                              <geom class="finger" type="box" pos="0.018 0 0" size="0.018 0.011 0.007" mass="0.02"/>
                            </body>
                          </body>
                          <body name="thumb_r" pos="0.095 0 -0.03">
                            <joint name="thumb_1_r" class="finger" axis="0 -1 0" range="-35 95"/>
                            <geom class="finger" type="box" pos="0.025 0 0" size="0.025 0.015 0.008" mass="0.03"/>
                            <body name="thumb_2_r" pos="0.05 0 0">
                              <joint name="thumb_2_r" class="finger" axis="0 -1 0" range="0 90"/>
                              <geom class="finger" type="box" pos="0.018 0 0" size="0.018 0.015 0.007" mass="0.02"/>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>

            <!-- Left arm: the right arm mirrored in y, axes and ranges from the reference. -->
            <body name="shoulder_1_l" pos="-0.035 0.232 0.485">
              <joint name="shoulder_1_l" class="arm" axis="0 1 0" range="-106.9 80"/>
              <geom class="joint_dark" type="sphere" size="0.06" mass="3.65"/>
              <body name="shoulder_2_l">
                <joint name="shoulder_2_l" class="arm" axis="-1 0 0" range="-94.6 13.9"/>
                <inertial pos="0 0 0" mass="2.5" diaginertia="0.005 0.005 0.005"/>
                <body name="upper_arm_l">
                  <joint name="upper_arm_l" class="arm" axis="0 -0.259 0.966" range="-69.7 108.3"/>
                  <geom name="upper_arm_l" type="capsule" fromto="0.003 0.012 -0.045 0.017 0.068 -0.255" size="0.045" mass="1.56"/>
                  <body name="elbow_l" pos="0.020 0.0802 -0.2994">
                    <joint name="elbow_l" class="arm" axis="0 -0.966 -0.259" range="-123.0 55"/>
                    <geom class="joint_dark" type="cylinder" fromto="0 0.045 0.012 0 -0.045 -0.012" size="0.045" mass="1.16"/>
                    <body name="forearm_l" pos="0 0.0073 0.0019">
                      <joint name="forearm_l" class="arm" axis="-1 0 0" range="-108.3 69.7"/>
                      <geom name="forearm_l" type="capsule" fromto="0.05 0 0 0.2 0 0" size="0.038" mass="2.27"/>
                      <body name="wrist_l" pos="0.24 0 0">
                        <joint name="wrist_1_l" class="arm" axis="0 0.259 -0.966" range="-29.4 24.1"/>
                        <geom class="joint_dark" type="sphere" size="0.032" mass="0.3"/>
                        <body name="hand_l">
                          <joint name="wrist_2_l" class="arm" axis="0 0.966 0.259" range="-38.4 44.3"/>
                          <site name="ft_l" pos="0 0 0" size="0.005"/>
                          <site name="tcp_l" pos="0.13 0 0" size="0.006" rgba="1 1 0 0"/>
                          <site name="marker_l" pos="0.085 0 0.057" size="0.004" rgba="1 1 1 0"/>
                          <geom name="palm_l" type="box" pos="0.055 0 0" size="0.04 0.038 0.028" mass="0.5"/>
                          <geom class="visual" type="cylinder" fromto="0.085 0 0.028 0.085 0 0.048" size="0.004" rgba="0.2 0.2 0.2 1"/>
                          <geom name="marker_l" class="marker" type="sphere" pos="0.085 0 0.057" size="0.01"/>
                          <site name="marker_b_l" pos="0.015 0.04 0.057" size="0.004" rgba="1 1 1 0"/>
                          <geom class="visual" type="cylinder" fromto="0.015 0.04 0.028 0.015 0.04 0.048" size="0.004" rgba="0.2 0.2 0.2 1"/>
                          <geom name="marker_b_l" class="marker" type="sphere" pos="0.015 0.04 0.057" size="0.01" rgba="0 0.85 0.85 1"/>
                          <site name="marker_c_l" pos="0.015 -0.04 0.057" size="0.004" rgba="1 1 1 0"/>
                          <geom class="visual" type="cylinder" fromto="0.015 -0.04 0.028 0.015 -0.04 0.048" size="0.004" rgba="0.2 0.2 0.2 1"/>
                          <geom name="marker_c_l" class="marker" type="sphere" pos="0.015 -0.04 0.057" size="0.01" rgba="0.85 0 0.85 1"/>
                          <body name="finger_a_l" pos="0.095 -0.02 0.03">
                            <joint name="finger_a1_l" class="finger" axis="0 1 0" range="-35 95"/>
                            <geom class="finger" type="box" pos="0.025 0 0" size="0.025 0.011 0.008" mass="0.03"/>
                            <body name="finger_a2_l" pos="0.05 0 0">
                              <joint name="finger_a2_l" class="finger" axis="0 1 0" range="0 90"/>
                              <geom class="finger" type="box" pos="0.018 0 0" size="0.018 0.011 0.007" mass="0.02"/>
                            </body>
                          </body>
                          <body name="finger_b_l" pos="0.095 0.02 0.03">
                            <joint name="finger_b1_l" class="finger" axis="0 1 0" range="-35 95"/>
                            <geom class="finger" type="box" pos="0.025 0 0" size="0.025 0.011 0.008" mass="0.03"/>
                            <body name="finger_b2_l" pos="0.05 0 0">
                              <joint name="finger_b2_l" class="finger" axis="0 1 0" range="0 90"/>
                              <geom class="finger" type="box" pos="0.018 0 0" size="0.018 0.011 0.007" mass="0.02"/>
                            </body>
                          </body>
                          <body name="thumb_l" pos="0.095 0 -0.03">
                            <joint name="thumb_1_l" class="finger" axis="0 -1 0" range="-35 95"/>
                            <geom class="finger" type="box" pos="0.025 0 0" size="0.025 0.015 0.008" mass="0.03"/>
                            <body name="thumb_2_l" pos="0.05 0 0">
                              <joint name="thumb_2_l" class="finger" axis="0 -1 0" range="0 90"/>
                              <geom class="finger" type="box" pos="0.018 0 0" size="0.018 0.015 0.007" mass="0.02"/>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>

            <!-- Head: neck lower pitch, roll, yaw; upper pitch; eye tilt; two eye pans. -->
            <body name="neck_pitch_link" pos="-0.035 0 0.603" gravcomp="1">
              <joint name="neck_pitch" class="head" axis="0 -1 0" range="-45 45"/>
              <geom class="joint_dark" type="cylinder" fromto="0 0 -0.02 0 0 0.12" size="0.04" mass="1"/>
              <body name="neck_roll_link" gravcomp="1">
                <joint name="neck_roll" class="head" axis="1 0 0" range="-45 45"/>
                <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
                <body name="neck_yaw_link" gravcomp="1">
                  <joint name="neck_yaw" class="head" axis="0 0 1" range="-45 45"/>
                  <inertial pos="0 0 0.06" mass="0.5" diaginertia="0.001 0.001 0.001"/>
                  <body name="head" pos="0 0 0.12" gravcomp="1">
                    <joint name="head_tilt" class="head" axis="0 -1 0" range="-45 45"/>
                    <geom name="skull" type="box" pos="-0.01 0 0.06" size="0.085 0.09 0.085" mass="5.5"/>
                    <geom class="visual" type="box" pos="0.076 0 0.0545" size="0.002 0.085 0.03" rgba="0.15 0.15 0.17 1"/>
                    <geom class="visual" type="box" pos="-0.01 0 0.15" size="0.07 0.075 0.008" rgba="0.30 0.31 0.34 1"/>
                    <body name="eye_tilt_link" pos="0.1 0 0.0545" gravcomp="1">
                      <joint name="eye_tilt" class="head" axis="0 1 0" range="-30 45"/>
                      <geom class="joint_dark" type="capsule" fromto="-0.012 -0.03 0 -0.012 0.03 0" size="0.006" mass="0.2"/>
                      <body name="eye_l" pos="0 0.0465 0" gravcomp="1">
                        <joint name="eye_pan_l" class="head" axis="0 0 -1" range="-30 30"/>
                        <geom type="sphere" size="0.018" mass="0.05" rgba="0.95 0.95 0.95 1"/>
                        <geom class="visual" type="cylinder" fromto="0.012 0 0 0.0195 0 0" size="0.009" rgba="0.05 0.05 0.05 1"/>
                        <site name="eye_l_cv" pos="0.02 0 0" xyaxes="0 -1 0 0 0 -1" size="0.003"/>
                        <camera name="eye_l" pos="0.02 0 0" xyaxes="0 -1 0 0 0 1" fovy="47.925"/>
                      </body>
                      <body name="eye_r" pos="0 -0.0465 0" gravcomp="1">
                        <joint name="eye_pan_r" class="head" axis="0 0 -1" range="-30 30"/>
                        <geom type="sphere" size="0.018" mass="0.05" rgba="0.95 0.95 0.95 1"/>
                        <geom class="visual" type="cylinder" fromto="0.012 0 0 0.0195 0 0" size="0.009" rgba="0.05 0.05 0.05 1"/>
                        <site name="eye_r_cv" pos="0.02 0 0" xyaxes="0 -1 0 0 0 -1" size="0.003"/>
                        <camera name="eye_r" pos="0.02 0 0" xyaxes="0 -1 0 0 0 1" fovy="47.925"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!--
    Actuation: every joint is a position servo of finite stiffness (kp [N m/rad]
    or [N/m]). The simulator integrates the controller's velocity commands into
    the servo references, so compliance (gravity sag) is part of the reality gap.
    Finger servos are force limited: closing on an object squeezes it with a
    bounded torque and each finger stops where it touches.
  -->
  <actuator>
    <position name="platform_x" joint="platform_x" kp="20000" kv="6000"/>
    <position name="platform_y" joint="platform_y" kp="20000" kv="6000"/>
    <position name="platform_yaw" joint="platform_yaw" kp="8000" kv="1500"/>
    <position name="hip_pitch" joint="hip_pitch" kp="30000" kv="600"/>
    <position name="hip_roll" joint="hip_roll" kp="30000" kv="600"/>
    <position name="hip_yaw" joint="hip_yaw" kp="30000" kv="600"/>

    <position name="shoulder_1_r" joint="shoulder_1_r" kp="1500" kv="40"/>
    <position name="shoulder_2_r" joint="shoulder_2_r" kp="1500" kv="40"/>
    <position name="upper_arm_r" joint="upper_arm_r" kp="800" kv="20"/>
    <position name="elbow_r" joint="elbow_r" kp="800" kv="20"/>
    <position name="forearm_r" joint="forearm_r" kp="300" kv="8"/>
    <position name="wrist_1_r" joint="wrist_1_r" kp="150" kv="4"/>
    <position name="wrist_2_r" joint="wrist_2_r" kp="150" kv="4"/>
    <position name="shoulder_1_l" joint="shoulder_1_l" kp="1500" kv="40"/>
    <position name="shoulder_2_l" joint="shoulder_2_l" kp="1500" kv="40"/>
    <position name="upper_arm_l" joint="upper_arm_l" kp="800" kv="20"/>
    <position name="elbow_l" joint="elbow_l" kp="800" kv="20"/>
    <position name="forearm_l" joint="forearm_l" kp="300" kv="8"/>
    <position name="wrist_1_l" joint="wrist_1_l" kp="150" kv="4"/>
    <position name="wrist_2_l" joint="wrist_2_l" kp="150" kv="4"/>

    <position name="neck_pitch" joint="neck_pitch" kp="400" kv="8"/>
    <position name="neck_roll" joint="neck_roll" kp="400" kv="8"/>
    <position name="neck_yaw" joint="neck_yaw" kp="400" kv="8"/>
    <position name="head_tilt" joint="head_tilt" kp="400" kv="8"/>
    <position name="eye_tilt" joint="eye_tilt" kp="200" kv="2.5"/>
    <position name="eye_pan_l" joint="eye_pan_l" kp="200" kv="2.5"/>
    <position name="eye_pan_r" joint="eye_pan_r" kp="200" kv="2.5"/>

    <position name="finger_a1_r" joint="finger_a1_r" kp="4" kv="0.05" forcerange="-1.2 1.2"/>
    <position name="finger_a2_r" joint="finger_a2_r" kp="3" kv="0.03" forcerange="-0.6 0.6"/>
    <position name="finger_b1_r" joint="finger_b1_r" kp="4" kv="0.05" forcerange="-1.2 1.2"/>
    <position name="finger_b2_r" joint="finger_b2_r" kp="3" kv="0.03" forcerange="-0.6 0.6"/>
    <position name="thumb_1_r" joint="thumb_1_r" kp="8" kv="0.1" forcerange="-2.4 2.4"/>
    <position name="thumb_2_r" joint="thumb_2_r" kp="4" kv="0.05" forcerange="-1.0 1.0"/>
    <position name="finger_a1_l" joint="finger_a1_l" kp="4" kv="0.05" forcerange="-1.2 1.2"/>
    <position name="finger_a2_l" joint="finger_a2_l" kp="3" kv="0.03" forcerange="-0.6 0.6"/>
    <position name="finger_b1_l" joint="finger_b1_l" kp="4" kv="0.05" forcerange="-1.2 1.2"/>
    <position name="finger_b2_l" joint="finger_b2_l" kp="3" kv="0.03" forcerange="-0.6 0.6"/>
    <position name="thumb_1_l" joint="thumb_1_l" kp="8" kv="0.1" forcerange="-2.4 2.4"/>
    <position name="thumb_2_l" joint="thumb_2_l" kp="4" kv="0.05" forcerange="-1.0 1.0"/>
  </actuator>

  <!-- 6-axis force/torque sensors between each forearm-wrist chain and its hand. -->
  <sensor>
    <force name="ft_force_r" site="ft_r"/>
    <torque name="ft_torque_r" site="ft_r"/>
    <force name="ft_force_l" site="ft_l"/>
    <torque name="ft_torque_l" site="ft_l"/>
  </sensor>
</mujoco>
