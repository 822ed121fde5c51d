<mujoco model="ur5">
  <!-- Universal Robots UR5 with a generic parallel gripper, written for jaxgrasp.
       Kinematics (names, joint origins, axes, limits, masses) follow the ROS ur_description UR5 URDF:
       every body frame equals the URDF link frame; base_link is at the world origin.
       gripper_base sits at the URDF tool0 frame (z = flange normal); fingers slide along +-y.
       Visual geoms are simple primitives (group 1), collision proxies are spheres (group 3).
       euler = URDF rpy (fixed axes X, Y, Z). -->
  <compiler angle="radian" eulerseq="XYZ" autolimits="true"/>

  <default>
    <joint damping="1" armature="0.01"/>
    <default class="visual">
      <geom group="1" contype="0" conaffinity="0" density="0" rgba="0.75 0.77 0.8 1"/>
      <default class="cap">
        <geom rgba="0.35 0.55 0.75 1"/>
      </default>
      <default class="flange">
        <geom rgba="0.3 0.3 0.32 1"/>
      </default>
      <default class="gripper">
        <geom rgba="0.2 0.2 0.22 1"/>
      </default>
      <default class="finger">
        <geom rgba="0.55 0.55 0.58 1"/>
      </default>
    </default>
    <default class="sphere">
      <geom type="sphere" group="3" contype="0" conaffinity="0" density="0" rgba="0.9 0.3 0.2 0.35"/>
    </default>
  </default>

  <custom>
    <text name="jaxgrasp:arm:arm"
          data="joints=shoulder_pan_joint shoulder_lift_joint elbow_joint wrist_1_joint wrist_2_joint wrist_3_joint;tcp=tcp;gripper=gripper_base"/>
  </custom>

  <worldbody>
    <body name="base_link">
      <inertial pos="0 0 0" mass="4" diaginertia="0.00443333156 0.00443333156 0.0072"/>
      <geom type="cylinder" fromto="0 0 0 0 0 0.086" size="0.075" class="visual"/>
      <geom pos="0 0 0.043" size="0.081452" class="sphere"/>
      <body name="shoulder_link" pos="0 0 0.089159">
        <inertial pos="0 0 0" mass="3.7" diaginertia="0.010267495893 0.010267495893 0.00666"/>
        <joint name="shoulder_pan_joint" axis="0 0 1" range="-6.28318530718 6.28318530718" limited="true"/>
        <geom type="cylinder" fromto="0 0 -0.05 0 0 0.065" size="0.06" class="visual"/>
        <geom type="cylinder" fromto="0 0 0 0 0.076 0" size="0.06" class="visual"/>
        <geom pos="0 0 -0.02125" size="0.061532" class="sphere"/>
        <geom pos="0 0 0.03625" size="0.061532" class="sphere"/>
        <geom pos="0 0.038 0" size="0.066021" class="sphere"/>
        <body name="upper_arm_link" pos="0 0.13585 0" euler="0 1.57079632679 0">
          <inertial pos="0 0 0.28" mass="8.393" diaginertia="0.22689067591 0.22689067591 0.0151074"/>
          <joint name="shoulder_lift_joint" axis="0 1 0" range="-6.28318530718 6.28318530718" limited="true"/>
          <geom type="cylinder" fromto="0 -0.06 0 0 0.06 0" size="0.06" class="cap"/>
          <geom type="cylinder" fromto="0 0 0.06 0 0 0.37" size="0.045" class="visual"/>
          <geom type="cylinder" fromto="0 -0.055 0.425 0 0.06 0.425" size="0.05" class="cap"/>
          <geom pos="0 -0.03 0" size="0.062082" class="sphere"/>
          <geom pos="0 0.03 0" size="0.062082" class="sphere"/>
          <geom pos="0 0 0.091" size="0.049644" class="sphere"/>
          <geom pos="0 0 0.153" size="0.049644" class="sphere"/>
          <geom pos="0 0 0.215" size="0.049644" class="sphere"/>
          <geom pos="0 0 0.277" size="0.049644" class="sphere"/>
          <geom pos="0 0 0.339" size="0.049644" class="sphere"/>
          <geom pos="0 -0.02625 0.425" size="0.052676" class="sphere"/>
          <geom pos="0 0.03125 0.425" size="0.052676" class="sphere"/>
          <body name="forearm_link" pos="0 -0.1197 0.425">
            <inertial pos="0 0 0.25" mass="2.275" diaginertia="0.049443313556 0.049443313556 0.004095"/>
            <joint name="elbow_joint" axis="0 1 0" range="-3.14159265359 3.14159265359" limited="true"/>
            <geom type="cylinder" fromto="0 -0.06 0 0 0.065 0" size="0.05" class="cap"/>
            <geom type="cylinder" fromto="0 0 0.05 0 0 0.35" size="0.038" class="visual"/>
            <geom type="cylinder" fromto="0 -0.05 0.39225 0 0.045 0.39225" size="0.045" class="cap"/>
            <geom pos="0 -0.02875 0" size="0.053962" class="sphere"/>
            <geom pos="0 0.03375 0" size="0.053962" class="sphere"/>
            <geom pos="0 0 0.08" size="0.043415" class="sphere"/>
            <geom pos="0 0 0.14" size="0.043415" class="sphere"/>
            <geom pos="0 0 0.2" size="0.043415" class="sphere"/>
            <geom pos="0 0 0.26" size="0.043415" class="sphere"/>
            <geom pos="0 0 0.32" size="0.043415" class="sphere"/>
            <geom pos="0 -0.02625 0.39225" size="0.045883" class="sphere"/>
            <geom pos="0 0.02125 0.39225" size="0.045883" class="sphere"/>
            <body name="wrist_1_link" pos="0 0 0.39225" euler="0 1.57079632679 0">
              <inertial pos="0 0 0" mass="1.219" diaginertia="0.111172755531 0.111172755531 0.21942"/>
              <joint name="wrist_1_joint" axis="0 1 0" range="-6.28318530718 6.28318530718" limited="true"/>
              <geom type="cylinder" fromto="0 0.093 -0.045 0 0.093 0.045" size="0.045" class="cap"/>
              <geom pos="0 0.093 -0.0225" size="0.045312" class="sphere"/>
              <geom pos="0 0.093 0.0225" size="0.045312" class="sphere"/>
              <body name="wrist_2_link" pos="0 0.093 0">
                <inertial pos="0 0 0" mass="1.219" diaginertia="0.111172755531 0.111172755531 0.21942"/>
                <joint name="wrist_2_joint" axis="0 0 1" range="-6.28318530718 6.28318530718" limited="true"/>
                <geom type="cylinder" fromto="0 -0.045 0.09465 0 0.045 0.09465" size="0.045" class="cap"/>
                <geom pos="0 -0.0225 0.09465" size="0.045312" class="sphere"/>
                <geom pos="0 0.0225 0.09465" size="0.045312" class="sphere"/>
                <body name="wrist_3_link" pos="0 0 0.09465">
                  <inertial pos="0 0 0" mass="0.1879" diaginertia="0.0171364731454 0.0171364731454 0.033822"/>
                  <joint name="wrist_3_joint" axis="0 1 0" range="-6.28318530718 6.28318530718" limited="true"/>
                  <geom type="cylinder" fromto="0 0.045 0 0 0.0823 0" size="0.032" class="flange"/>
                  <geom pos="0 0.06365 0" size="0.032038" class="sphere"/>
                  <body name="gripper_base" pos="0 0.0823 0" euler="-1.57079632679 0 0">
                    <inertial pos="0 0 0.045" mass="0.5" diaginertia="4e-4 3e-4 3e-4"/>
                    <geom type="cylinder" fromto="0 0 0 0 0 0.02" size="0.032" class="gripper"/>
                    <geom type="box" pos="0 0 0.0525" size="0.025 0.045 0.0325" class="gripper"/>
                    <geom pos="0 0 0.01" size="0.032" class="sphere"/>
                    <geom pos="0 -0.03 0.0525" size="0.038661" class="sphere"/>
                    <geom pos="0 0 0.0525" size="0.038661" class="sphere"/>
                    <geom pos="0 0.03 0.0525" size="0.038661" class="sphere"/>
                    <site name="tcp" pos="0 0 0.13" size="0.006" rgba="0 1 0 1"/>
                    <body name="finger_left" pos="0 0 0.085">
                      <inertial pos="0 0.004 0.0275" mass="0.02" diaginertia="5e-6 5e-6 2e-6"/>
                      <joint name="finger_left_joint" type="slide" axis="0 1 0" range="0 0.025" limited="true"/>
                      <geom type="box" pos="0 0.004 0.0275" size="0.01 0.004 0.0275" class="finger"/>
                      <geom pos="0 0.004 0.009167" size="0.009143" class="sphere"/>
                      <geom pos="0 0.004 0.0275" size="0.009143" class="sphere"/>
                      <geom pos="0 0.004 0.045833" size="0.009143" class="sphere"/>
                    </body>
                    <body name="finger_right" pos="0 0 0.085">
                      <inertial pos="0 -0.004 0.0275" mass="0.02" diaginertia="5e-6 5e-6 2e-6"/>
                      <joint name="finger_right_joint" type="slide" axis="0 -1 0" range="0 0.025" limited="true"/>
                      <geom type="box" pos="0 -0.004 0.0275" size="0.01 0.004 0.0275" class="finger"/>
                      <geom pos="0 -0.004 0.009167" size="0.009143" class="sphere"/>
                      <geom pos="0 -0.004 0.0275" size="0.009143" class="sphere"/>
                      <geom pos="0 -0.004 0.045833" size="0.009143" class="sphere"/>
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

  <keyframe>
    <!-- elbow up, TCP pointing down in front of the robot; fingers open 14 mm each -->
    <key name="home" qpos="0 -1.5708 1.5708 -1.5708 -1.5708 0 0.014 0.014"/>
  </keyframe>
</mujoco>
