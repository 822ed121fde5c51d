<mujoco model="yumi">
  <!-- ABB YuMi IRB 14000 with its servo grippers, written for jaxgrasp.
       Kinematics (names, joint origins, axes, limits) follow the yumi_description URDF
       (OrebroUniversity/yumi): every body frame equals the URDF link frame, with yumi_body at the
       world origin (the URDF's 0.1 m world lift is left out). Arm chain order: joints 1, 2, 7, 3, 4, 5, 6.
       Fingers slide along the gripper's x (URDF axis -x in each finger frame); the TCP sites have
       z = approach and y = closing axis (= gripper x). Visual geoms are primitives approximating the
       real shapes (group 1); collision proxies are spheres (group 3). euler = URDF rpy (fixed X, Y, Z). -->
  <compiler angle="radian" eulerseq="XYZ" autolimits="true"/>

  <default>
    <joint damping="0.5" armature="0.01"/>
    <default class="visual">
      <geom group="1" contype="0" conaffinity="0" density="0" rgba="0.92 0.92 0.92 1"/>
      <default class="base">
        <geom rgba="0.35 0.36 0.38 1"/>
      </default>
      <default class="body">
        <geom rgba="0.9 0.9 0.9 1"/>
      </default>
      <default class="white">
        <geom rgba="0.95 0.95 0.95 1"/>
      </default>
      <default class="grey">
        <geom rgba="0.55 0.56 0.58 1"/>
      </default>
      <default class="flange">
        <geom rgba="0.3 0.3 0.32 1"/>
      </default>
      <default class="gripper">
        <geom rgba="0.25 0.26 0.28 1"/>
      </default>
      <default class="finger">
        <geom rgba="0.6 0.6 0.62 1"/>
      </default>
    </default>
    <default class="sphere">
      <geom type="sphere" group="3" contype="0" conaffinity="0" density="0" rgba="0.9 0.3 0.2 0.35"/>
    </default>
  </default>

  <custom>
    <text name="jaxgrasp:arm:right" data="joints=yumi_joint_1_r yumi_joint_2_r yumi_joint_7_r yumi_joint_3_r yumi_joint_4_r yumi_joint_5_r yumi_joint_6_r;tcp=tcp_r;gripper=gripper_r_base"/>
    <text name="jaxgrasp:arm:left" data="joints=yumi_joint_1_l yumi_joint_2_l yumi_joint_7_l yumi_joint_3_l yumi_joint_4_l yumi_joint_5_l yumi_joint_6_l;tcp=tcp_l;gripper=gripper_l_base"/>
  </custom>

  <worldbody>
    <body name="yumi_body">
      <inertial pos="0 0 0" mass="15" diaginertia="0.5 0.6 0.3"/>
      <geom type="box" pos="-0.03 0 0.045" size="0.17 0.19 0.045" class="base"/>
      <geom type="box" pos="-0.07 0 0.255" size="0.1 0.11 0.165" class="body"/>
      <geom type="capsule" fromto="-0.04 -0.07 0.45 -0.04 0.07 0.45" size="0.08" class="body"/>
      <geom pos="-0.143333 -0.126667 0.045" size="0.091162" class="sphere"/>
      <geom pos="-0.143333 0 0.045" size="0.091162" class="sphere"/>
      <geom pos="-0.143333 0.126667 0.045" size="0.091162" class="sphere"/>
      <geom pos="-0.03 -0.126667 0.045" size="0.091162" class="sphere"/>
      <geom pos="-0.03 0 0.045" size="0.091162" class="sphere"/>
      <geom pos="-0.03 0.126667 0.045" size="0.091162" class="sphere"/>
      <geom pos="0.083333 -0.126667 0.045" size="0.091162" class="sphere"/>
      <geom pos="0.083333 0 0.045" size="0.091162" class="sphere"/>
      <geom pos="0.083333 0.126667 0.045" size="0.091162" class="sphere"/>
      <geom pos="-0.12 -0.055 0.145" size="0.087466" class="sphere"/>
      <geom pos="-0.12 -0.055 0.255" size="0.087466" class="sphere"/>
      <geom pos="-0.12 -0.055 0.365" size="0.087466" class="sphere"/>
      <geom pos="-0.12 0.055 0.145" size="0.087466" class="sphere"/>
      <geom pos="-0.12 0.055 0.255" size="0.087466" class="sphere"/>
      <geom pos="-0.12 0.055 0.365" size="0.087466" class="sphere"/>
      <geom pos="-0.02 -0.055 0.145" size="0.087466" class="sphere"/>
      <geom pos="-0.02 -0.055 0.255" size="0.087466" class="sphere"/>
      <geom pos="-0.02 -0.055 0.365" size="0.087466" class="sphere"/>
      <geom pos="-0.02 0.055 0.145" size="0.087466" class="sphere"/>
      <geom pos="-0.02 0.055 0.255" size="0.087466" class="sphere"/>
      <geom pos="-0.02 0.055 0.365" size="0.087466" class="sphere"/>
      <geom pos="-0.04 -0.07 0.45" size="0.082321" class="sphere"/>
      <geom pos="-0.04 0 0.45" size="0.082321" class="sphere"/>
      <geom pos="-0.04 0.07 0.45" size="0.082321" class="sphere"/>
      <!-- right arm -->
      <body name="yumi_link_1_r" pos="0.05355 -0.0725 0.41492" euler="-0.9795 -0.5682 -2.3155">
        <inertial pos="0 -0.03 0.12" mass="2" diaginertia="0.1 0.1 0.1"/>
        <joint name="yumi_joint_1_r" axis="0 0 1" range="-2.94087978961 2.94087978961" limited="true"/>
        <geom type="capsule" fromto="0 0 0.03 0.03 0 0.1" size="0.05" class="white"/>
        <geom pos="0 0 0.03" size="0.05" class="sphere"/>
        <geom pos="0.015 0 0.065" size="0.05" class="sphere"/>
        <geom pos="0.03 0 0.1" size="0.05" class="sphere"/>
        <body name="yumi_link_2_r" pos="0.03 0 0.1" euler="1.57079632679 0 0">
          <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
          <joint name="yumi_joint_2_r" axis="0 0 1" range="-2.50454747661 0.759218224618" limited="true"/>
          <geom type="capsule" fromto="0 0 0 -0.03 0.17283 0" size="0.045" class="white"/>
          <geom pos="0 0 0" size="0.048663" class="sphere"/>
          <geom pos="-0.01 0.05761 0" size="0.048663" class="sphere"/>
          <geom pos="-0.02 0.11522 0" size="0.048663" class="sphere"/>
          <geom pos="-0.03 0.17283 0" size="0.048663" class="sphere"/>
          <body name="yumi_link_3_r" pos="-0.03 0.17283 0" euler="-1.57079632679 0 0">
            <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
            <joint name="yumi_joint_7_r" axis="0 0 1" range="-2.94087978961 2.94087978961" limited="true"/>
            <geom type="capsule" fromto="0 0 0 -0.04188 0 0.07873" size="0.042" class="grey"/>
            <geom pos="0 0 0" size="0.04255" class="sphere"/>
            <geom pos="-0.02094 0 0.039365" size="0.04255" class="sphere"/>
            <geom pos="-0.04188 0 0.07873" size="0.04255" class="sphere"/>
            <body name="yumi_link_4_r" pos="-0.04188 0 0.07873" euler="1.57079632679 -1.57079632679 0">
              <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
              <joint name="yumi_joint_3_r" axis="0 0 1" range="-2.15548162621 1.3962634016" limited="true"/>
              <geom type="capsule" fromto="0 0 0 0.0405 0.16461 0" size="0.04" class="white"/>
              <geom pos="0 0 0" size="0.043972" class="sphere"/>
              <geom pos="0.0135 0.05487 0" size="0.043972" class="sphere"/>
              <geom pos="0.027 0.10974 0" size="0.043972" class="sphere"/>
              <geom pos="0.0405 0.16461 0" size="0.043972" class="sphere"/>
              <body name="yumi_link_5_r" pos="0.0405 0.16461 0" euler="-1.57079632679 0 0">
                <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
                <joint name="yumi_joint_4_r" axis="0 0 1" range="-5.06145483078 5.06145483078" limited="true"/>
                <geom type="capsule" fromto="0 0 0 -0.027 0 0.10039" size="0.037" class="grey"/>
                <geom pos="0 0 0" size="0.040216" class="sphere"/>
                <geom pos="-0.0135 0 0.050195" size="0.040216" class="sphere"/>
                <geom pos="-0.027 0 0.10039" size="0.040216" class="sphere"/>
                <body name="yumi_link_6_r" pos="-0.027 0 0.10039" euler="1.57079632679 0 0">
                  <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
                  <joint name="yumi_joint_5_r" axis="0 0 1" range="-1.53588974176 2.40855436775" limited="true"/>
                  <geom type="capsule" fromto="0 0 0 0.027 0.029 0" size="0.035" class="white"/>
                  <geom pos="0 0 0" size="0.035218" class="sphere"/>
                  <geom pos="0.027 0.029 0" size="0.035218" class="sphere"/>
                  <body name="yumi_link_7_r" pos="0.027 0.029 0" euler="-1.57079632679 0 0">
                    <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
                    <joint name="yumi_joint_6_r" axis="0 0 1" range="-3.99680398707 3.99680398707" limited="true"/>
                    <geom type="cylinder" fromto="0 0 -0.01 0 0 0.007" size="0.03" class="flange"/>
                    <geom pos="0 0 -0.0015" size="0.03" class="sphere"/>
                    <body name="gripper_r_base" pos="0 0 0.007" euler="0 0 3.14159265359">
                      <inertial pos="0 0 0.04" mass="0.2" diaginertia="1e-4 1e-4 1e-4"/>
                      <geom type="box" pos="0 0 0.04185" size="0.035 0.02 0.04185" class="gripper"/>
                      <geom pos="-0.0175 0 0.020925" size="0.028825" class="sphere"/>
                      <geom pos="-0.0175 0 0.062775" size="0.028825" class="sphere"/>
                      <geom pos="0.0175 0 0.020925" size="0.028825" class="sphere"/>
                      <geom pos="0.0175 0 0.062775" size="0.028825" class="sphere"/>
                      <site name="tcp_r" pos="0 0 0.118" quat="0.707106781186548 0 0 -0.707106781186548" size="0.005" rgba="0 1 0 1"/>
                      <!-- URDF finger frames sit at y = -+0.0065 and slide along -x; each finger's geometry is
                           offset by +0.0065 in its own y so that both pads are centred on the gripper's y = 0 -->
                      <body name="gripper_r_finger_r" pos="0 -0.0065 0.0837">
                        <inertial pos="-0.004 0.0065 0.0225" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
                        <joint name="gripper_r_joint" type="slide" axis="-1 0 0" range="0 0.025" limited="true"/>
                        <geom type="box" pos="-0.004 0.0065 0.0225" size="0.004 0.01 0.0225" class="finger"/>
                        <geom pos="-0.004 0.0065 0.0075" size="0.008124" class="sphere"/>
                        <geom pos="-0.004 0.0065 0.0225" size="0.008124" class="sphere"/>
                        <geom pos="-0.004 0.0065 0.0375" size="0.008124" class="sphere"/>
                      </body>
                      <body name="gripper_r_finger_l" pos="0 0.0065 0.0837" euler="0 0 3.14159265359">
                        <inertial pos="-0.004 0.0065 0.0225" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
                        <joint name="gripper_r_joint_m" type="slide" axis="-1 0 0" range="0 0.025" limited="true"/>
                        <geom type="box" pos="-0.004 0.0065 0.0225" size="0.004 0.01 0.0225" class="finger"/>
                        <geom pos="-0.004 0.0065 0.0075" size="0.008124" class="sphere"/>
                        <geom pos="-0.004 0.0065 0.0225" size="0.008124" class="sphere"/>
                        <geom pos="-0.004 0.0065 0.0375" size="0.008124" class="sphere"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <!-- left arm -->
      <body name="yumi_link_1_l" pos="0.05355 0.07250 0.41492" euler="0.9781 -0.5716 2.3180">
        <inertial pos="0 -0.03 0.12" mass="2" diaginertia="0.1 0.1 0.1"/>
        <joint name="yumi_joint_1_l" axis="0 0 1" range="-2.94087978961 2.94087978961" limited="true"/>
        <geom type="capsule" fromto="0 0 0.03 0.03 0 0.1" size="0.05" class="white"/>
        <geom pos="0 0 0.03" size="0.05" class="sphere"/>
        <geom pos="0.015 0 0.065" size="0.05" class="sphere"/>
        <geom pos="0.03 0 0.1" size="0.05" class="sphere"/>
        <body name="yumi_link_2_l" pos="0.03 0 0.1" euler="1.57079632679 0 0">
          <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
          <joint name="yumi_joint_2_l" axis="0 0 1" range="-2.50454747661 0.759218224618" limited="true"/>
          <geom type="capsule" fromto="0 0 0 -0.03 0.17283 0" size="0.045" class="white"/>
          <geom pos="0 0 0" size="0.048663" class="sphere"/>
          <geom pos="-0.01 0.05761 0" size="0.048663" class="sphere"/>
          <geom pos="-0.02 0.11522 0" size="0.048663" class="sphere"/>
          <geom pos="-0.03 0.17283 0" size="0.048663" class="sphere"/>
          <body name="yumi_link_3_l" pos="-0.03 0.17283 0" euler="-1.57079632679 0 0">
            <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
            <joint name="yumi_joint_7_l" axis="0 0 1" range="-2.94087978961 2.94087978961" limited="true"/>
            <geom type="capsule" fromto="0 0 0 -0.04188 0 0.07873" size="0.042" class="grey"/>
            <geom pos="0 0 0" size="0.04255" class="sphere"/>
            <geom pos="-0.02094 0 0.039365" size="0.04255" class="sphere"/>
            <geom pos="-0.04188 0 0.07873" size="0.04255" class="sphere"/>
            <body name="yumi_link_4_l" pos="-0.04188 0 0.07873" euler="1.57079632679 -1.57079632679 0">
              <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
              <joint name="yumi_joint_3_l" axis="0 0 1" range="-2.15548162621 1.3962634016" limited="true"/>
              <geom type="capsule" fromto="0 0 0 0.0405 0.16461 0" size="0.04" class="white"/>
              <geom pos="0 0 0" size="0.043972" class="sphere"/>
              <geom pos="0.0135 0.05487 0" size="0.043972" class="sphere"/>
              <geom pos="0.027 0.10974 0" size="0.043972" class="sphere"/>
              <geom pos="0.0405 0.16461 0" size="0.043972" class="sphere"/>
              <body name="yumi_link_5_l" pos="0.0405 0.16461 0" euler="-1.57079632679 0 0">
                <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
                <joint name="yumi_joint_4_l" axis="0 0 1" range="-5.06145483078 5.06145483078" limited="true"/>
                <geom type="capsule" fromto="0 0 0 -0.027 0 0.10039" size="0.037" class="grey"/>
                <geom pos="0 0 0" size="0.040216" class="sphere"/>
                <geom pos="-0.0135 0 0.050195" size="0.040216" class="sphere"/>
                <geom pos="-0.027 0 0.10039" size="0.040216" class="sphere"/>
                <body name="yumi_link_6_l" pos="-0.027 0 0.10039" euler="1.57079632679 0 0">
                  <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
                  <joint name="yumi_joint_5_l" axis="0 0 1" range="-1.53588974176 2.40855436775" limited="true"/>
                  <geom type="capsule" fromto="0 0 0 0.027 0.029 0" size="0.035" class="white"/>
                  <geom pos="0 0 0" size="0.035218" class="sphere"/>
                  <geom pos="0.027 0.029 0" size="0.035218" class="sphere"/>
                  <body name="yumi_link_7_l" pos="0.027 0.029 0" euler="-1.57079632679 0 0">
                    <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.1 0.1"/>
                    <joint name="yumi_joint_6_l" axis="0 0 1" range="-3.99680398707 3.99680398707" limited="true"/>
                    <geom type="cylinder" fromto="0 0 -0.01 0 0 0.007" size="0.03" class="flange"/>
                    <geom pos="0 0 -0.0015" size="0.03" class="sphere"/>
                    <body name="gripper_l_base" pos="0 0 0.007" euler="0 0 3.14159265359">
                      <inertial pos="0 0 0.04" mass="0.2" diaginertia="1e-4 1e-4 1e-4"/>
                      <geom type="box" pos="0 0 0.04185" size="0.035 0.02 0.04185" class="gripper"/>
                      <geom pos="-0.0175 0 0.020925" size="0.028825" class="sphere"/>
                      <geom pos="-0.0175 0 0.062775" size="0.028825" class="sphere"/>
                      <geom pos="0.0175 0 0.020925" size="0.028825" class="sphere"/>
                      <geom pos="0.0175 0 0.062775" size="0.028825" class="sphere"/>
                      <site name="tcp_l" pos="0 0 0.118" quat="0.707106781186548 0 0 -0.707106781186548" size="0.005" rgba="0 1 0 1"/>
                      <!-- URDF finger frames sit at y = -+0.0065 and slide along -x; each finger's geometry is
                           offset by +0.0065 in its own y so that both pads are centred on the gripper's y = 0 -->
                      <body name="gripper_l_finger_r" pos="0 -0.0065 0.0837">
                        <inertial pos="-0.004 0.0065 0.0225" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
                        <joint name="gripper_l_joint" type="slide" axis="-1 0 0" range="0 0.025" limited="true"/>
                        <geom type="box" pos="-0.004 0.0065 0.0225" size="0.004 0.01 0.0225" class="finger"/>
                        <geom pos="-0.004 0.0065 0.0075" size="0.008124" class="sphere"/>
                        <geom pos="-0.004 0.0065 0.0225" size="0.008124" class="sphere"/>
                        <geom pos="-0.004 0.0065 0.0375" size="0.008124" class="sphere"/>
                      </body>
                      <body name="gripper_l_finger_l" pos="0 0.0065 0.0837" euler="0 0 3.14159265359">
                        <inertial pos="-0.004 0.0065 0.0225" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
                        <joint name="gripper_l_joint_m" type="slide" axis="-1 0 0" range="0 0.025" limited="true"/>
                        <geom type="box" pos="-0.004 0.0065 0.0225" size="0.004 0.01 0.0225" class="finger"/>
                        <geom pos="-0.004 0.0065 0.0075" size="0.008124" class="sphere"/>
                        <geom pos="-0.004 0.0065 0.0225" size="0.008124" class="sphere"/>
                        <geom pos="-0.004 0.0065 0.0375" size="0.008124" class="sphere"/>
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

  <keyframe>
    <!-- ready pose: elbows out, grippers pointing down, TCPs 0.36 m in front and 0.14 m above the base
         plane; fingers open 14 mm each. qpos order: right arm, right fingers, left arm, left fingers -->
    <key name="home" qpos="1.3 -1.26 -1.4 0.72 0.83 -1.34 1.16 0.014 0.014 -1.3 -1.26 1.4 0.72 -0.83 -1.34 -1.16 0.014 0.014"/>
  </keyframe>
</mujoco>
