<mujoco model="panda_push_stage_2">
  <!-- Franka Panda from gymnasium-robotics 1.4.2 (envs/assets/kitchen_franka/franka_assets, derived from github.com/vikashplus/franka by Vikash Kumar, Apache License 2.0); top level by coher-kit -->
  <compiler angle="radian" meshdir="../../assets" texturedir="../../assets"/>
  <option timestep="0.002" impratio="10" cone="elliptic">
    <flag warmstart="enable"/>
  </option>
  <default>
    <default class="/">
      <default class="panda">
        <joint pos="0 0 0" axis="0 0 1" limited="true" solreflimit="0.005 1" solimplimit="0.99 0.999 0.001"/>
        <position user="1002 40 2001 -0.005 0.005" ctrllimited="true" forcelimited="true"/>
        <default class="panda_viz">
          <geom type="mesh" contype="0" conaffinity="0" group="0" mass="0" rgba="0.95 0.99 0.92 1"/>
        </default>
        <default class="panda_col">
          <geom type="mesh" contype="1" conaffinity="1" group="3" rgba="0.5 0.6 0.7 1"/>
        </default>
        <default class="panda_arm">
          <joint damping="2"/>
        </default>
        <default class="panda_forearm">
          <joint damping="2"/>
        </default>
        <default class="panda_finger">
          <joint armature="5" damping="100"/>
          <geom contype="1" conaffinity="0" condim="6" group="3" friction="1 0.5 0.0001" solref="0.01 1" solimp="0.99 0.99 0.001" margin="0.001" rgba="0.5 0.6 0.7 0.4" user="0"/>
          <position user="1002 40 2001 -0.0001 0.0001"/>
        </default>
      </default>
      <default class="panda_overlay">
        <joint limited="false" armature="1" damping="1000" frictionloss="10"/>
        <geom type="mesh" contype="0" conaffinity="0" group="2" rgba="0.42 0.42 0.42 0.5"/>
      </default>
    </default>
  </default>
  <asset>
    <mesh name="link0_col" class="/" file="panda_link0_col.stl"/>
    <mesh name="link1_col" class="/" file="panda_link1_col.stl"/>
    <mesh name="link2_col" class="/" file="panda_link2_col.stl"/>
    <mesh name="link3_col" class="/" file="panda_link3_col.stl"/>
    <mesh name="link4_col" class="/" file="panda_link4_col.stl"/>
    <mesh name="link5_col" class="/" file="panda_link5_col.stl"/>
    <mesh name="link6_col" class="/" file="panda_link6_col.stl"/>
    <mesh name="link7_col" class="/" file="panda_link7_col.stl"/>
    <mesh name="hand_col" class="/" file="panda_hand_col.stl"/>
    <mesh name="finger_col" class="/" file="panda_finger_col.stl" scale="1.75 1 1.75"/>
    <mesh name="link0_viz" class="/" file="panda_link0_vis.stl"/>
    <mesh name="link1_viz" class="/" file="panda_link1_vis.stl"/>
    <mesh name="link2_viz" class="/" file="panda_link2_vis.stl"/>
    <mesh name="link3_viz" class="/" file="panda_link3_vis.stl"/>
    <mesh name="link4_viz" class="/" file="panda_link4_vis.stl"/>
    <mesh name="link5_viz" class="/" file="panda_link5_vis.stl"/>
    <mesh name="link6_viz" class="/" file="panda_link6_vis.stl"/>
    <mesh name="link7_viz" class="/" file="panda_link7_vis.stl"/>
    <mesh name="hand_viz" class="/" file="panda_hand_vis.stl"/>
    <mesh name="finger_viz" class="/" file="panda_finger_col.stl" scale="1.75 1 1.75"/>
    <material name="floor_mat" class="/" specular="0" shininess="0.5" reflectance="0" rgba="0.2 0.2 0.2 1"/>
    <material name="table_mat" class="/" specular="0" shininess="0.5" reflectance="0" rgba="0.93 0.93 0.93 1"/>
    <material name="block_mat" class="/" specular="0" shininess="0.5" reflectance="0" rgba="0.2 0.2 0.2 1"/>
  </asset>
  <worldbody>
    <body name="panda0_link0" childclass="panda">
      <geom class="panda_viz" mesh="link0_viz"/>
      <geom class="panda_col" mass="2.91242" mesh="link0_col"/>
      <body name="panda0_link1" pos="0 0 0.333" gravcomp="1">
        <joint name="robot:panda0_joint1" class="panda_arm" range="-2.8973 2.8973"/>
        <geom class="panda_viz" mesh="link1_viz"/>
        <geom class="panda_col" mass="2.7063" mesh="link1_col"/>
        <body name="panda0_link2" pos="0 0 0" quat="0.707107 -0.707107 0 0" gravcomp="1">
          <joint name="robot:panda0_joint2" class="panda_arm" range="-1.7628 1.7628"/>
          <geom class="panda_viz" mesh="link2_viz"/>
          <geom class="panda_col" mass="2.73046" mesh="link2_col"/>
          <body name="panda0_link3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0" gravcomp="1">
            <joint name="robot:panda0_joint3" class="panda_arm" range="-2.8973 2.8973"/>
            <geom class="panda_viz" mesh="link3_viz"/>
            <geom class="panda_col" mass="2.04104" mesh="link3_col"/>
            <body name="panda0_link4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0" gravcomp="1">
              <joint name="robot:panda0_joint4" class="panda_arm" range="-3.0718 -0.4"/>
              <geom class="panda_viz" mesh="link4_viz"/>
              <geom class="panda_col" mass="2.08129" mesh="link4_col"/>
              <body name="panda0_link5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0" gravcomp="1">
                <joint name="robot:panda0_joint5" class="panda_forearm" range="-2.8973 2.8973"/>
                <geom class="panda_viz" mesh="link5_viz"/>
                <geom class="panda_col" mass="3.00049" mesh="link5_col"/>
                <body name="panda0_link6" pos="0 0 0" euler="1.57 0 1.57" gravcomp="1">
                  <joint name="robot:panda0_joint6" class="panda_forearm" range="-1.6573 2.1127"/>
                  <geom class="panda_viz" mesh="link6_viz"/>
                  <geom class="panda_col" mass="1.3235" mesh="link6_col"/>
                  <body name="panda0_link7" pos="0.088 0 0" euler="1.57 0 0.7854" gravcomp="1">
                    <joint name="robot:panda0_joint7" class="panda_forearm" range="-2.8973 2.8973"/>
                    <geom class="panda_viz" mesh="link7_viz"/>
                    <geom class="panda_col" mass="0.2" mesh="link7_col"/>
                    <geom class="panda_viz" pos="0 0 0.107" quat="0.92388 0 0 -0.382683" mesh="hand_viz"/>
                    <geom class="panda_col" mass="0.81909" pos="0 0 0.107" quat="0.92388 0 0 -0.382683" mesh="hand_col"/>
                    <site name="end_effector" pos="0 0 0.21" euler="0 0 -0.785398" size="0.01"/>
                    <body name="panda0_leftfinger" childclass="panda_finger" pos="0 0 0.1654" quat="0.92388 0 0 -0.382683" gravcomp="1">
                      <inertial pos="-1.57863e-05 0.0118731 0.0434103" quat="0.705868 0.0310348 -0.0314925 0.706962" mass="0.0927059" diaginertia="6.57134e-05 6.09611e-05 1.09932e-05"/>
                      <joint name="robot:panda0_finger_joint1" class="panda_finger" type="slide" axis="0 1 0" range="0 0.04"/>
                      <geom class="panda_viz" mesh="finger_viz"/>
                      <geom type="capsule" size="0.007" fromto="0.009 0.006 0.0875 -0.009 0.009 0.0875"/>
                      <geom type="capsule" size="0.007" fromto="0.009 0.009 0.0875 -0.009 0.006 0.0875"/>
                      <geom type="capsule" size="0.0075" fromto="0.009 0.007 0.0775 -0.009 0.01 0.0775"/>
                      <geom type="capsule" size="0.0075" fromto="0.009 0.01 0.0775 -0.009 0.007 0.0775"/>
                      <geom type="capsule" size="0.0082" fromto="0.009 0.008 0.0675 -0.009 0.011 0.0675"/>
                      <geom type="capsule" size="0.0082" fromto="0.009 0.011 0.0675 -0.009 0.008 0.0675"/>
                      <geom type="capsule" size="0.009" fromto="0.009 0.009 0.0575 -0.009 0.012 0.0575"/>
                      <geom type="capsule" size="0.009" fromto="0.009 0.012 0.0575 -0.009 0.009 0.0575"/>
                      <geom type="capsule" size="0.01" fromto="0.009 0.0105 0.0475 -0.009 0.0135 0.0475"/>
                      <geom type="capsule" size="0.01" fromto="0.009 0.0135 0.0475 -0.009 0.0105 0.0475"/>
                      <geom type="capsule" size="0.011" fromto="0.009 0.012 0.035 -0.009 0.015 0.035"/>
                      <geom type="capsule" size="0.011" fromto="0.009 0.015 0.035 -0.009 0.012 0.035"/>
                      <geom type="box" size="0.0185 0.012 0.0175" pos="0 0.014 0.015" euler="0.03 0 0"/>
                    </body>
                    <body name="panda0_rightfinger" childclass="panda_finger" pos="0 0 0.1654" quat="0.92388 0 0 -0.382683" gravcomp="1">
                      <inertial pos="1.57863e-05 -0.0118731 0.0434103" quat="0.705868 -0.0310348 0.0314925 0.706962" mass="0.0927059" diaginertia="6.57134e-05 6.09611e-05 1.09932e-05"/>
                      <joint name="robot:panda0_finger_joint2" class="panda_finger" type="slide" axis="0 -1 0" range="0 0.04"/>
                      <geom class="panda_viz" quat="0 0 0 1" mesh="finger_viz"/>
                      <geom type="capsule" size="0.007" fromto="0.009 -0.006 0.0875 -0.009 -0.009 0.0875"/>
                      <geom type="capsule" size="0.007" fromto="0.009 -0.009 0.0875 -0.009 -0.006 0.0875"/>
                      <geom type="capsule" size="0.0075" fromto="0.009 -0.007 0.0775 -0.009 -0.01 0.0775"/>
                      <geom type="capsule" size="0.0075" fromto="0.009 -0.01 0.0775 -0.009 -0.007 0.0775"/>
                      <geom type="capsule" size="0.0082" fromto="0.009 -0.008 0.0675 -0.009 -0.011 0.0675"/>
                      <geom type="capsule" size="0.0082" fromto="0.009 -0.011 0.0675 -0.009 -0.008 0.0675"/>
                      <geom type="capsule" size="0.009" fromto="0.009 -0.009 0.0575 -0.009 -0.012 0.0575"/>
                      <geom type="capsule" size="0.009" fromto="0.009 -0.012 0.0575 -0.009 -0.009 0.0575"/>
                      <geom type="capsule" size="0.01" fromto="0.009 -0.0105 0.0475 -0.009 -0.0135 0.0475"/>
                      <geom type="capsule" size="0.01" fromto="0.009 -0.0135 0.0475 -0.009 -0.0105 0.0475"/>
                      <geom type="capsule" size="0.011" fromto="0.009 -0.012 0.035 -0.009 -0.015 0.035"/>
                      <geom type="capsule" size="0.011" fromto="0.009 -0.015 0.035 -0.009 -0.012 0.035"/>
                      <geom type="box" size="0.0185 0.012 0.0175" pos="0 -0.014 0.015" euler="-0.03 0 0"/>
                    </body>
                    <body name="robot0:gripper_link" pos="0 0 0.24" quat="0.27059805 0.65328148 -0.27059805 0.65328148">
                      <site name="robot0:grip" group="1" size="0.01 0.01 0.01" rgba="1 0 0 0.5"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <geom name="floor0" class="/" type="plane" condim="3" size="0.85 0.7 1" material="floor_mat" pos="0.4 0 -0.4"/>
    <body name="floor0" pos="0.4 0 -0.4">
      <site name="target0" class="/" type="sphere" pos="0 0 0.5" size="0.02 0.02 0.02" rgba="1 0 0 1"/>
    </body>
    <geom name="panda_stand" class="/" type="box" contype="0" conaffinity="0" size="0.11 0.11 0.2" pos="0 0 -0.2" rgba="0.3 0.3 0.3 1"/>
    <body name="robot0:mocap" pos="0 0 0" mocap="true">
      <geom class="/" type="box" contype="0" conaffinity="0" size="0.005 0.005 0.005" rgba="0 0.5 0 0.7"/>
      <geom class="/" type="box" contype="0" conaffinity="0" size="1 0.005 0.005" rgba="0 0.5 0 0.1"/>
      <geom class="/" type="box" contype="0" conaffinity="0" size="0.005 1 0.001" rgba="0 0.5 0 0.1"/>
      <geom class="/" type="box" contype="0" conaffinity="0" size="0.005 0.005 1" rgba="0 0.5 0 0.1"/>
    </body>
    <body name="table0" pos="0.4 0 -0.2">
      <geom class="/" type="box" size="0.25 0.35 0.2" material="table_mat" mass="2000"/>
    </body>
    <body name="object0" pos="0.025 0.025 0.025">
      <joint name="object0:joint" class="/" type="free" damping="0.01"/>
      <geom name="object0" class="/" type="box" condim="6" size="0.025 0.025 0.025" material="block_mat" mass="2"/>
      <site name="object0" class="/" type="sphere" size="0.02 0.02 0.02" rgba="1 0 0 1"/>
    </body>
    <light name="light0" class="/" directional="true" castshadow="false" pos="0 0 4" dir="0 0 -1" ambient="0.2 0.2 0.2" diffuse="0.8 0.8 0.8" specular="0.3 0.3 0.3"/>
    <body name="obstacle0" pos="0.55 0.1 0.05" quat="1 0 0 0">
      <geom name="obstacle0" class="/" type="box" condim="6" size="0.1 0.01 0.05" rgba="1 0 1 1"/>
    </body>
    <body name="obstacle1" pos="0.25 0.1 0.05" quat="1 0 0 0">
      <geom name="obstacle1" class="/" type="box" condim="6" size="0.1 0.01 0.05" rgba="1 0 1 1"/>
    </body>
    <site name="object_region" class="/" type="box" pos="0.4 0.25 0.025" size="0.15 0.1 0.025" rgba="1 0.85 0 0.25"/>
    <site name="goal_region" class="/" type="box" pos="0.4 -0.25 0.025" size="0.2 0.1 0.025" rgba="0.1 0.3 1 0.25"/>
  </worldbody>
  <equality>
    <weld class="/" solref="0.02 1" solimp="0.9 0.95 0.001" body1="robot0:mocap" body2="robot0:gripper_link"/>
  </equality>
  <actuator>
    <position name="robot0:finger1" class="/" ctrlrange="0 0.04" ctrllimited="true" forcelimited="true" forcerange="-70 70" joint="robot:panda0_finger_joint1" kp="5000"/>
    <position name="robot0:finger2" class="/" ctrlrange="0 0.04" ctrllimited="true" forcelimited="true" forcerange="-70 70" joint="robot:panda0_finger_joint2" kp="5000"/>
  </actuator>
  <custom>
    <text name="robot_source" data="Franka Panda from gymnasium-robotics 1.4.2 (envs/assets/kitchen_franka/franka_assets, derived from github.com/vikashplus/franka by Vikash Kumar, Apache License 2.0); top level by coher-kit"/>
    <text name="coher_kit_source" data="sha256=c0f1bd3ce370dfbf355cd6febc8b297c942770cd6add8ed19c08e12b4b974acc stage=2"/>
  </custom>
</mujoco>
