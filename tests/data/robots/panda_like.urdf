<?xml version="1.0" encoding="utf-8"?>
<!-- A Franka Emika Panda-like 7-DoF arm with its two-finger hand, written for the tests of
     torch_rwpo from the published kinematic parameters (Franka's modified DH table:
     d1 = 0.333, d3 = 0.316, a4 = 0.0825, a5 = -0.0825, d5 = 0.384, a7 = 0.088, flange
     0.107 m), joint limits, velocity and torque limits. Masses and inertias are rounded
     values of the right size, not identified ones. Written as a ROS description ships:
     package:// meshes that are not here, materials, safety controllers, a mimic finger. -->
<robot name="panda_like">
  <material name="white"><color rgba="0.95 0.95 0.95 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>

  <link name="panda_link0">
    <visual><geometry><mesh filename="package://franka_description/meshes/visual/link0.dae"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/link0.stl"/></geometry></collision>
    <inertial><origin xyz="-0.041 0 0.05"/><mass value="2.9"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="panda_link1">
    <visual><geometry><mesh filename="package://franka_description/meshes/visual/link1.dae"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/link1.stl"/></geometry></collision>
    <inertial><origin xyz="0 -0.0324 -0.0675"/><mass value="2.74"/><inertia ixx="0.018" ixy="0" ixz="0" iyy="0.018" iyz="0" izz="0.005"/></inertial>
  </link>
  <link name="panda_link2">
    <visual><geometry><mesh filename="package://franka_description/meshes/visual/link2.dae"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/link2.stl"/></geometry></collision>
    <inertial><origin xyz="0 -0.0678 0.0386"/><mass value="2.74"/><inertia ixx="0.018" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.018"/></inertial>
  </link>
  <link name="panda_link3">
    <visual><geometry><mesh filename="package://franka_description/meshes/visual/link3.dae"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/link3.stl"/></geometry></collision>
    <inertial><origin xyz="0.0444 0.0277 -0.0346"/><mass value="2.38"/><inertia ixx="0.008" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.005"/></inertial>
  </link>
  <link name="panda_link4">
    <visual><geometry><mesh filename="package://franka_description/meshes/visual/link4.dae"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/link4.stl"/></geometry></collision>
    <inertial><origin xyz="-0.0385 0.0392 0.0275"/><mass value="2.38"/><inertia ixx="0.008" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.005"/></inertial>
  </link>
  <link name="panda_link5">
    <visual><geometry><mesh filename="package://franka_description/meshes/visual/link5.dae"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/link5.stl"/></geometry></collision>
    <inertial><origin xyz="0 0.0388 -0.1"/><mass value="2.74"/><inertia ixx="0.03" ixy="0" ixz="0" iyy="0.027" iyz="0" izz="0.006"/></inertial>
  </link>
  <link name="panda_link6">
    <visual><geometry><mesh filename="package://franka_description/meshes/visual/link6.dae"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/link6.stl"/></geometry></collision>
    <inertial><origin xyz="0.051 0.0089 0.0065"/><mass value="1.55"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.005"/></inertial>
  </link>
  <link name="panda_link7">
    <visual><geometry><mesh filename="package://franka_description/meshes/visual/link7.dae"/></geometry><material name="dark"/></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/link7.stl"/></geometry></collision>
    <inertial><origin xyz="0.0108 0.0108 0.0799"/><mass value="0.54"/><inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/></inertial>
  </link>
  <link name="panda_link8"/>
  <link name="panda_hand">
    <visual><geometry><mesh filename="package://franka_description/meshes/visual/hand.dae"/></geometry><material name="dark"/></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/hand.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0.03"/><mass value="0.73"/><inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0009" iyz="0" izz="0.0017"/></inertial>
  </link>
  <link name="panda_hand_tcp"/>
  <link name="panda_leftfinger">
    <visual><geometry><mesh filename="package://franka_description/meshes/visual/finger.dae"/></geometry><material name="dark"/></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/finger.stl"/></geometry></collision>
    <inertial><mass value="0.015"/><inertia ixx="2.4e-6" ixy="0" ixz="0" iyy="2.4e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <link name="panda_rightfinger">
    <visual><origin rpy="0 0 3.141592653589793"/><geometry><mesh filename="package://franka_description/meshes/visual/finger.dae"/></geometry><material name="dark"/></visual>
    <collision><origin rpy="0 0 3.141592653589793"/><geometry><mesh filename="package://franka_description/meshes/collision/finger.stl"/></geometry></collision>
    <inertial><mass value="0.015"/><inertia ixx="2.4e-6" ixy="0" ixz="0" iyy="2.4e-6" iyz="0" izz="1e-6"/></inertial>
  </link>

  <joint name="panda_joint1" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-2.8973" soft_upper_limit="2.8973"/>
    <origin rpy="0 0 0" xyz="0 0 0.333"/>
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-2.8973" upper="2.8973" velocity="2.1750"/>
    <dynamics damping="0.1" friction="0.0"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-1.7628" soft_upper_limit="1.7628"/>
    <origin rpy="-1.5707963267948966 0 0" xyz="0 0 0"/>
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-1.7628" upper="1.7628" velocity="2.1750"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-2.8973" soft_upper_limit="2.8973"/>
    <origin rpy="1.5707963267948966 0 0" xyz="0 -0.316 0"/>
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-2.8973" upper="2.8973" velocity="2.1750"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-3.0718" soft_upper_limit="-0.0698"/>
    <origin rpy="1.5707963267948966 0 0" xyz="0.0825 0 0"/>
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-3.0718" upper="-0.0698" velocity="2.1750"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-2.8973" soft_upper_limit="2.8973"/>
    <origin rpy="-1.5707963267948966 0 0" xyz="-0.0825 0.384 0"/>
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <axis xyz="0 0 1"/>
    <limit effort="12" lower="-2.8973" upper="2.8973" velocity="2.6100"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-0.0175" soft_upper_limit="3.7525"/>
    <origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/>
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <axis xyz="0 0 1"/>
    <limit effort="12" lower="-0.0175" upper="3.7525" velocity="2.6100"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-2.8973" soft_upper_limit="2.8973"/>
    <origin rpy="1.5707963267948966 0 0" xyz="0.088 0 0"/>
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <axis xyz="0 0 1"/>
    <limit effort="12" lower="-2.8973" upper="2.8973" velocity="2.6100"/>
  </joint>
  <joint name="panda_joint8" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0.107"/>
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
  </joint>
  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/>
    <child link="panda_hand"/>
    <origin rpy="0 0 -0.7853981633974483" xyz="0 0 0"/>
  </joint>
  <joint name="panda_hand_tcp_joint" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0.1034"/>
    <parent link="panda_hand"/>
    <child link="panda_hand_tcp"/>
  </joint>
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/>
    <child link="panda_leftfinger"/>
    <origin rpy="0 0 0" xyz="0 0 0.0584"/>
    <axis xyz="0 1 0"/>
    <limit effort="100" lower="0.0" upper="0.04" velocity="0.2"/>
    <dynamics damping="0.3"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/>
    <child link="panda_rightfinger"/>
    <origin rpy="0 0 0" xyz="0 0 0.0584"/>
    <axis xyz="0 -1 0"/>
    <limit effort="100" lower="0.0" upper="0.04" velocity="0.2"/>
    <mimic joint="panda_finger_joint1"/>
    <dynamics damping="0.3"/>
  </joint>
</robot>
