<mujoco model="pick_and_place_stage_1">
  <compiler coordinate="local" angle="radian" meshdir="../../assets" texturedir="../../assets"/>
  <option timestep="0.002">
    <flag warmstart="enable"/>
  </option>
  <default>
    <default class="/">
      <default class="robot0:fetch">
        <joint stiffness="0" armature="1" damping="50" frictionloss="0"/>
        <geom type="mesh" material="robot0:geomMat" solref="0.01 1" solimp="0.99 0.99 0.01" margin="0.001" rgba="1 1 1 1" user="0"/>
        <default class="robot0:fetchGripper">
          <joint type="slide" limited="true" solreflimit="0.01 1" solimplimit="0.99 0.999 0.01" armature="100" damping="1000"/>
          <geom type="box" condim="4" margin="0.001" rgba="0.356 0.361 0.376 1" user="0"/>
        </default>
        <default class="robot0:grey">
          <geom rgba="0.356 0.361 0.376 1"/>
        </default>
        <default class="robot0:blue">
          <geom rgba="0.086 0.506 0.767 1"/>
        </default>
      </default>
    </default>
  </default>
  <asset>
    <texture class="/" type="skybox" builtin="gradient" rgb1="0.44 0.85 0.56" rgb2="0.46 0.87 0.58" width="32" height="32"/>
    <texture name="texture_block" class="/" file="block.png" gridsize="3 4" gridlayout=".U..LFRB.D.."/>
    <material name="floor_mat" class="/" specular="0" shininess="0.5" reflectance="0" rgba="0.2 0.2 0.2 1"/>
    <material name="table_mat" class="/" specular="0" shininess="0.5" reflectance="0" rgba="0.93 0.93 0.93 1"/>
    <material name="block_mat" class="/" specular="0" shininess="0.5" reflectance="0" rgba="0.2 0.2 0.2 1"/>
    <material name="puck_mat" class="/" specular="0" shininess="0.5" reflectance="0" rgba="0.2 0.2 0.2 1"/>
    <material name="robot0:geomMat" class="/" specular="0.4" shininess="0.03"/>
    <material name="robot0:gripper_finger_mat" class="/" specular="0.4" shininess="0.03" reflectance="0"/>
    <material name="robot0:gripper_mat" class="/" specular="0.4" shininess="0.03" reflectance="0"/>
    <material name="robot0:arm_mat" class="/" specular="0.4" shininess="0.03" reflectance="0"/>
    <material name="robot0:head_mat" class="/" specular="0.4" shininess="0.03" reflectance="0"/>
    <material name="robot0:torso_mat" class="/" specular="0.4" shininess="0.03" reflectance="0"/>
    <material name="robot0:base_mat" class="/" specular="0.4" shininess="0.03" reflectance="0"/>
    <mesh name="robot0:base_link" class="/" file="base_link_collision.stl"/>
    <mesh name="robot0:bellows_link" class="/" file="bellows_link_collision.stl"/>
    <mesh name="robot0:elbow_flex_link" class="/" file="elbow_flex_link_collision.stl"/>
    <mesh name="robot0:estop_link" class="/" file="estop_link.stl"/>
    <mesh name="robot0:forearm_roll_link" class="/" file="forearm_roll_link_collision.stl"/>
    <mesh name="robot0:gripper_link" class="/" file="gripper_link.stl"/>
    <mesh name="robot0:head_pan_link" class="/" file="head_pan_link_collision.stl"/>
    <mesh name="robot0:head_tilt_link" class="/" file="head_tilt_link_collision.stl"/>
    <mesh name="robot0:l_wheel_link" class="/" file="l_wheel_link_collision.stl"/>
    <mesh name="robot0:laser_link" class="/" file="laser_link.stl"/>
    <mesh name="robot0:r_wheel_link" class="/" file="r_wheel_link_collision.stl"/>
    <mesh name="robot0:torso_lift_link" class="/" file="torso_lift_link_collision.stl"/>
    <mesh name="robot0:shoulder_pan_link" class="/" file="shoulder_pan_link_collision.stl"/>
    <mesh name="robot0:shoulder_lift_link" class="/" file="shoulder_lift_link_collision.stl"/>
    <mesh name="robot0:upperarm_roll_link" class="/" file="upperarm_roll_link_collision.stl"/>
    <mesh name="robot0:wrist_flex_link" class="/" file="wrist_flex_link_collision.stl"/>
    <mesh name="robot0:wrist_roll_link" class="/" file="wrist_roll_link_collision.stl"/>
    <mesh name="robot0:torso_fixed_link" class="/" file="torso_fixed_link.stl"/>
  </asset>
  <worldbody>
    <geom name="floor0" class="/" type="plane" condim="3" size="0.85 0.7 1" material="floor_mat" pos="0.8 0.75 0"/>
    <body name="floor0" pos="0.8 0.75 0">
      <site name="target0" class="/" type="sphere" pos="0 0 0.5" size="0.02 0.02 0.02" rgba="1 0 0 1"/>
    </body>
    <body name="robot0:mocap" pos="0 0 0" mocap="true">
      <geom class="/" type="box" contype="0" conaffinity="0" size="0.005 0.005 0.005" pos="0 0 0" rgba="0 0.5 0 0.7"/>
      <geom class="/" type="box" contype="0" conaffinity="0" size="1 0.005 0.005" pos="0 0 0" rgba="0 0.5 0 0.1"/>
      <geom class="/" type="box" contype="0" conaffinity="0" size="0.005 1 0.001" pos="0 0 0" rgba="0 0.5 0 0.1"/>
      <geom class="/" type="box" contype="0" conaffinity="0" size="0.005 0.005 1" pos="0 0 0" rgba="0 0.5 0 0.1"/>
    </body>
    <body name="robot0:base_link" childclass="robot0:fetch" pos="0.2869 0.2641 0">
      <joint name="robot0:slide0" type="slide" pos="0 0 0" axis="1 0 0" armature="0.0001" damping="1e+11"/>
      <joint name="robot0:slide1" type="slide" pos="0 0 0" axis="0 1 0" armature="0.0001" damping="1e+11"/>
      <joint name="robot0:slide2" type="slide" pos="0 0 0" axis="0 0 1" armature="0.0001" damping="1e+11"/>
      <inertial pos="-0.0036 0 0.0014" quat="0.7605 -0.0133 -0.0061 0.6491" mass="70.1294" diaginertia="1.2869 1.2236 0.9868"/>
      <geom name="robot0:base_link" class="robot0:grey" material="robot0:base_mat" mesh="robot0:base_link"/>
      <body name="robot0:torso_lift_link" pos="-0.0869 0 0.3774">
        <inertial pos="-0.0013 -0.0009 0.2935" quat="0.9993 -0.0006 0.0336 0.0185" mass="10.7796" diaginertia="0.3365 0.3354 0.0943"/>
        <joint name="robot0:torso_lift_joint" type="slide" axis="0 0 1" limited="true" range="0.0386 0.3861" damping="10000000"/>
        <geom name="robot0:torso_lift_link" material="robot0:torso_mat" mesh="robot0:torso_lift_link"/>
        <body name="robot0:head_pan_link" pos="0.0531 0 0.603">
          <inertial pos="0.0321 0.0161 0.039" quat="0.5148 0.5451 -0.453 0.4823" mass="2.2556" diaginertia="0.0185 0.0128 0.0095"/>
          <joint name="robot0:head_pan_joint" axis="0 0 1" limited="true" range="-1.57 1.57"/>
          <geom name="robot0:head_pan_link" class="robot0:grey" material="robot0:head_mat" mesh="robot0:head_pan_link"/>
          <body name="robot0:head_tilt_link" pos="0.1425 0 0.058">
            <inertial pos="0.0081 0.0025 0.0113" quat="0.6458 0.66 -0.274 0.2689" mass="0.9087" diaginertia="0.0063 0.0059 0.0014"/>
            <joint name="robot0:head_tilt_joint" axis="0 1 0" limited="true" range="-0.76 1.45" ref="0.06" damping="1000"/>
            <geom name="robot0:head_tilt_link" class="robot0:blue" material="robot0:head_mat" mesh="robot0:head_tilt_link"/>
            <body name="robot0:head_camera_link" pos="0.055 0 0.0225">
              <inertial pos="0.055 0 0.0225" mass="0" diaginertia="0 0 0"/>
              <body name="robot0:head_camera_rgb_frame" pos="0 0.02 0">
                <inertial pos="0 0.02 0" mass="0" diaginertia="0 0 0"/>
                <body name="robot0:head_camera_rgb_optical_frame" pos="0 0 0" quat="0.5 -0.5 0.5 -0.5">
                  <inertial pos="0 0 0" quat="0.5 -0.5 0.5 -0.5" mass="0" diaginertia="0 0 0"/>
                  <camera name="head_camera_rgb" fovy="50" pos="0 0 0" euler="3.1415 0 0"/>
                </body>
              </body>
              <body name="robot0:head_camera_depth_frame" pos="0 0.045 0">
                <inertial pos="0 0.045 0" mass="0" diaginertia="0 0 0"/>
                <body name="robot0:head_camera_depth_optical_frame" pos="0 0 0" quat="0.5 -0.5 0.5 -0.5">
                  <inertial pos="0 0 0" quat="0.5 -0.5 0.5 -0.5" mass="0" diaginertia="0 0 0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
        <body name="robot0:shoulder_pan_link" pos="0.1195 0 0.3486">
          <inertial pos="0.0927 -0.0056 0.0564" quat="-0.1364 0.7624 -0.1562 0.613" mass="2.5587" diaginertia="0.009 0.0086 0.0041"/>
          <joint name="robot0:shoulder_pan_joint" axis="0 0 1" limited="true" range="-1.6056 1.6056"/>
          <geom name="robot0:shoulder_pan_link" material="robot0:arm_mat" mesh="robot0:shoulder_pan_link"/>
          <body name="robot0:shoulder_lift_link" pos="0.117 0 0.06">
            <inertial pos="0.1432 0.0072 -0.0001" quat="0.4382 0.4382 0.555 0.555" mass="2.6615" diaginertia="0.0116 0.0112 0.0023"/>
            <joint name="robot0:shoulder_lift_joint" axis="0 1 0" limited="true" range="-1.221 1.518"/>
            <geom name="robot0:shoulder_lift_link" class="robot0:blue" material="robot0:arm_mat" mesh="robot0:shoulder_lift_link"/>
            <body name="robot0:upperarm_roll_link" pos="0.219 0 0">
              <inertial pos="0.1165 0.0014 0" quat="-0.0136 0.707 0.0136 0.707" mass="2.3311" diaginertia="0.0047 0.0045 0.0019"/>
              <joint name="robot0:upperarm_roll_joint" axis="1 0 0" limited="false"/>
              <geom name="robot0:upperarm_roll_link" material="robot0:arm_mat" mesh="robot0:upperarm_roll_link"/>
              <body name="robot0:elbow_flex_link" pos="0.133 0 0">
                <inertial pos="0.1279 0.0073 0" quat="0.4332 0.4332 0.5589 0.5589" mass="2.1299" diaginertia="0.0086 0.0084 0.002"/>
                <joint name="robot0:elbow_flex_joint" axis="0 1 0" limited="true" range="-2.251 2.251"/>
                <geom name="robot0:elbow_flex_link" class="robot0:blue" material="robot0:arm_mat" mesh="robot0:elbow_flex_link"/>
                <body name="robot0:forearm_roll_link" pos="0.197 0 0">
                  <inertial pos="0.1097 -0.0266 0" quat="-0.0715 0.7035 0.0715 0.7035" mass="1.6563" diaginertia="0.0035 0.0031 0.0015"/>
                  <joint name="robot0:forearm_roll_joint" axis="1 0 0" limited="false" stiffness="10" armature="2.7538" damping="3.5247" frictionloss="0"/>
                  <geom name="robot0:forearm_roll_link" material="robot0:arm_mat" mesh="robot0:forearm_roll_link"/>
                  <body name="robot0:wrist_flex_link" pos="0.1245 0 0">
                    <inertial pos="0.0882 0.0009 -0.0001" quat="0.4895 0.4895 0.5103 0.5103" mass="1.725" diaginertia="0.0042 0.0042 0.0018"/>
                    <joint name="robot0:wrist_flex_joint" axis="0 1 0" limited="true" range="-2.16 2.16"/>
                    <geom name="robot0:wrist_flex_link" class="robot0:blue" material="robot0:arm_mat" mesh="robot0:wrist_flex_link"/>
                    <body name="robot0:wrist_roll_link" pos="0.1385 0 0">
                      <inertial pos="0.0095 0.0004 -0.0002" mass="0.1354" diaginertia="0.0001 0.0001 0.0001"/>
                      <joint name="robot0:wrist_roll_joint" axis="1 0 0" limited="false"/>
                      <geom name="robot0:wrist_roll_link" material="robot0:arm_mat" mesh="robot0:wrist_roll_link"/>
                      <body name="robot0:gripper_link" pos="0.1664 0 0" euler="0 0 0">
                        <inertial pos="-0.09 -0.0001 -0.0017" quat="0 0.7071 0 0.7071" mass="1.5175" diaginertia="0.0024 0.0019 0.0013"/>
                        <geom name="robot0:gripper_link" material="robot0:gripper_mat" mesh="robot0:gripper_link"/>
                        <body name="robot0:gripper_camera_link" pos="0.055 0 0.0225">
                          <body name="robot0:gripper_camera_rgb_frame" pos="0 0.02 0">
                            <body name="robot0:gripper_camera_rgb_optical_frame" pos="0 0 0" quat="0.5 -0.5 0.5 -0.5">
                              <camera name="gripper_camera_rgb" fovy="50" pos="0 0 0" euler="3.1415 0 0"/>
                            </body>
                          </body>
                          <body name="robot0:gripper_camera_depth_frame" pos="0 0.045 0">
                            <body name="robot0:gripper_camera_depth_optical_frame" pos="0 0 0" quat="0.5 -0.5 0.5 -0.5"/>
                          </body>
                        </body>
                        <body name="robot0:r_gripper_finger_link" childclass="robot0:fetchGripper" pos="0 0.0159 0">
                          <inertial pos="-0.01 0 0" mass="4" diaginertia="0.1 0.1 0.1"/>
                          <joint name="robot0:r_gripper_finger_joint" axis="0 1 0" range="0 0.05"/>
                          <geom name="robot0:r_gripper_finger_link" type="box" condim="4" size="0.0385 0.007 0.0135" material="robot0:gripper_finger_mat" friction="1 0.05 0.01" pos="0 -0.008 0"/>
                        </body>
                        <body name="robot0:l_gripper_finger_link" childclass="robot0:fetchGripper" pos="0 -0.0159 0">
                          <inertial pos="-0.01 0 0" mass="4" diaginertia="0.1 0.1 0.1"/>
                          <joint name="robot0:l_gripper_finger_joint" axis="0 -1 0" range="0 0.05"/>
                          <geom name="robot0:l_gripper_finger_link" type="box" condim="4" size="0.0385 0.007 0.0135" material="robot0:gripper_finger_mat" friction="1 0.05 0.01" pos="0 0.008 0"/>
                        </body>
                        <site name="robot0:grip" pos="0.02 0 0" size="0.02 0.02 0.02" rgba="0 0 0 0"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="robot0:estop_link" pos="-0.1246 0.2389 0.3113" quat="0.7071 0.7071 0 0">
        <inertial pos="0.0024 -0.0033 0.0067" quat="0.3774 -0.1814 0.1375 0.8977" mass="0.002" diaginertia="0 0 0"/>
        <geom name="robot0:estop_link" mesh="robot0:estop_link" rgba="0.8 0 0 1"/>
      </body>
      <body name="robot0:laser_link" pos="0.235 0 0.2878" quat="0 1 0 0">
        <inertial pos="-0.0306 0.0007 0.0552" quat="0.5878 0.5378 -0.4578 0.3945" mass="0.0083" diaginertia="0 0 0"/>
        <geom name="robot0:laser_link" mesh="robot0:laser_link" rgba="0.7922 0.8196 0.9333 1"/>
        <camera name="lidar" fovy="25" pos="0 0 0.02" euler="1.55 -1.55 3.14"/>
      </body>
      <body name="robot0:torso_fixed_link" pos="-0.0869 0 0.3774">
        <inertial pos="-0.0722 0.0057 0.2656" quat="0.9995 0.0249 0.0177 0.011" mass="13.2775" diaginertia="0.3865 0.3394 0.1009"/>
        <geom name="robot0:torso_fixed_link" class="robot0:blue" mesh="robot0:torso_fixed_link"/>
      </body>
      <body name="robot0:external_camera_body_0" pos="0 0 0">
        <camera name="external_camera_0" fovy="43.3" pos="1.3 0 1.2" euler="0 0.75 1.57"/>
      </body>
    </body>
    <body name="table0" pos="1.3 0.75 0.2">
      <geom class="/" type="box" size="0.25 0.35 0.2" material="table_mat" mass="2000"/>
    </body>
    <body name="object0" pos="0.025 0.025 0.025">
      <joint name="object0:joint" class="/" type="free" damping="0.01"/>
      <geom name="object0" class="/" type="box" condim="3" size="0.025 0.025 0.025" material="block_mat" mass="2"/>
      <site name="object0" class="/" type="sphere" pos="0 0 0" size="0.02 0.02 0.02" rgba="1 0 0 1"/>
    </body>
    <light name="light0" class="/" directional="true" castshadow="false" pos="0 0 4" dir="0 0 -1" ambient="0.2 0.2 0.2" diffuse="0.8 0.8 0.8" specular="0.3 0.3 0.3"/>
    <body name="obstacle0" pos="1.45 0.8 0.65" quat="1 0 0 0">
      <geom name="obstacle0" class="/" type="box" condim="6" size="0.1 0.01 0.25" rgba="1 0 1 1"/>
    </body>
    <site name="object_region" class="/" type="box" pos="1.3 1 0.425" size="0.15 0.1 0.025" rgba="1 0.85 0 0.25"/>
    <site name="goal_region" class="/" type="box" pos="1.3 0.5 0.65" size="0.2 0.1 0.25" rgba="0.1 0.3 1 0.25"/>
  </worldbody>
  <contact>
    <exclude body1="robot0:r_gripper_finger_link" body2="robot0:l_gripper_finger_link"/>
    <exclude body1="robot0:torso_lift_link" body2="robot0:torso_fixed_link"/>
    <exclude body1="robot0:torso_lift_link" body2="robot0:shoulder_pan_link"/>
  </contact>
  <equality>
    <weld class="/" solref="0.02 1" solimp="0.9 0.95 0.001" body1="robot0:mocap" body2="robot0:gripper_link"/>
  </equality>
  <actuator>
    <position name="robot0:l_gripper_finger_joint" class="/" ctrlrange="0 0.2" user="1" ctrllimited="true" joint="robot0:l_gripper_finger_joint" kp="30000"/>
    <position name="robot0:r_gripper_finger_joint" class="/" ctrlrange="0 0.2" user="1" ctrllimited="true" joint="robot0:r_gripper_finger_joint" kp="30000"/>
  </actuator>
  <custom>
    <text name="coher_kit_source" data="sha256=6feb72caf66c457930bb798e31e710f00ab55e53d02044a48c3414780ade5c6e stage=1"/>
  </custom>
</mujoco>
