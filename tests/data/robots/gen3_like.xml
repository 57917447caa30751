<!-- A Kinova Gen3-like 7-DoF arm in MJCF, written for the tests of torch_rwpo from the
     Gen3's published kinematic parameters (its DH table: d1 = -0.2848, d2 = -0.0118,
     d3 = -0.4208, d4 = -0.0128, d5 = -0.3143, d7 = -0.1674 m, split between the actuator
     frames as below), its joint ranges (joints 2, 4 and 6 limited to +-138, +-152 and
     +-128 deg; joints 1, 3, 5 and 7 turn without limits) and link masses; inertias are
     rounded values of the right size. Written as a MuJoCo model ships: degrees, default
     classes, capsule geoms, a base mesh whose file is not here, position actuators and a
     keyframe. The tool frame is the site "pinch". -->
<mujoco model="gen3_like">
  <compiler angle="degree" autolimits="true"/>
  <option integrator="implicitfast"/>

  <default>
    <default class="gen3">
      <joint axis="0 0 1" damping="0.5" armature="0.1"/>
      <geom type="capsule" size="0.045" rgba="0.75 0.75 0.78 1" contype="1" conaffinity="1"/>
      <position kp="100" kv="10"/>
      <default class="limited_2">
        <joint range="-138 138"/>
      </default>
      <default class="limited_4">
        <joint range="-152 152"/>
      </default>
      <default class="limited_6">
        <joint range="-128 128"/>
      </default>
    </default>
  </default>

  <asset>
    <mesh name="base_mesh" file="assets/base_link.stl"/>
    <material name="dark" rgba="0.2 0.2 0.22 1"/>
  </asset>

  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <body name="base_link" childclass="gen3">
      <inertial pos="-0.0006 -0.0002 0.0926" mass="1.697" diaginertia="0.0046 0.0047 0.0021"/>
      <geom type="mesh" mesh="base_mesh" material="dark"/>
      <body name="shoulder_link" pos="0 0 0.15643" euler="180 0 0">
        <inertial pos="0 -0.015 -0.115" mass="1.377" diaginertia="0.0046 0.0046 0.0014"/>
        <joint name="joint_1"/>
        <geom fromto="0 0 0 0 0 -0.128"/>
        <body name="half_arm_1_link" pos="0 0.005375 -0.12838" euler="90 0 0">
          <inertial pos="0 -0.099 -0.013" mass="1.163" diaginertia="0.011 0.001 0.011"/>
          <joint name="joint_2" class="limited_2"/>
          <geom fromto="0 0 0 0 -0.21 0"/>
          <body name="half_arm_2_link" pos="0 -0.21038 -0.006375" euler="-90 0 0">
            <inertial pos="0 -0.006 -0.118" mass="1.163" diaginertia="0.010 0.010 0.001"/>
            <joint name="joint_3"/>
            <geom fromto="0 0 0 0 0 -0.21"/>
            <body name="forearm_link" pos="0 0.006375 -0.21038" euler="90 0 0">
              <inertial pos="0 -0.075 -0.016" mass="0.93" diaginertia="0.008 0.0006 0.008"/>
              <joint name="joint_4" class="limited_4"/>
              <geom fromto="0 0 0 0 -0.208 0" size="0.04"/>
              <body name="spherical_wrist_1_link" pos="0 -0.20843 -0.006375" euler="-90 0 0">
                <inertial pos="0 0.0095 -0.061" mass="0.678" diaginertia="0.0017 0.0017 0.0004"/>
                <joint name="joint_5"/>
                <geom fromto="0 0 0 0 0 -0.106" size="0.035"/>
                <body name="spherical_wrist_2_link" pos="0 0.00017505 -0.10593" euler="90 0 0">
                  <inertial pos="0 -0.045 -0.0099" mass="0.678" diaginertia="0.0017 0.0004 0.0017"/>
                  <joint name="joint_6" class="limited_6"/>
                  <geom fromto="0 0 0 0 -0.106 0" size="0.035"/>
                  <body name="bracelet_link" pos="0 -0.10593 -0.00017505" euler="-90 0 0">
                    <inertial pos="0 -0.0093 -0.063" mass="0.5" diaginertia="0.0006 0.0005 0.0003"/>
                    <joint name="joint_7"/>
                    <geom fromto="0 0 0 0 0 -0.06" size="0.04"/>
                    <site name="pinch" pos="0 0 -0.061525" euler="180 0 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position class="gen3" name="a1" joint="joint_1" ctrlrange="-360 360"/>
    <position class="gen3" name="a2" joint="joint_2" ctrlrange="-138 138"/>
    <position class="gen3" name="a3" joint="joint_3" ctrlrange="-360 360"/>
    <position class="gen3" name="a4" joint="joint_4" ctrlrange="-152 152"/>
    <position class="gen3" name="a5" joint="joint_5" ctrlrange="-360 360"/>
    <position class="gen3" name="a6" joint="joint_6" ctrlrange="-128 128"/>
    <position class="gen3" name="a7" joint="joint_7" ctrlrange="-360 360"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 15 180 -130 0 55 90" ctrl="0 15 180 -130 0 55 90"/>
  </keyframe>
</mujoco>
