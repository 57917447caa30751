<?xml version="1.0" encoding="utf-8"?>
<!-- A UFACTORY xArm 6-like 6-DoF arm, written for the tests of torch_rwpo from the xArm 6's
     published modified DH parameters (d1 = 0.267 m; a2 = 0.289489 m with the joint 2/3
     offsets of -/+ 1.3849 rad, i.e. (0.0535, -0.2845) in joint 2's frame; a3 = 0.0775,
     d4 = 0.3425, a5 = 0.076, d6 = 0.097 m), its joint limits, velocity and torque limits;
     masses and inertias are rounded values of the right size. Laid out as a ROS 1
     description ships: <transmission> blocks, <gazebo> references and plugin, materials,
     and meshes by relative and package:// paths, of which only the first links' are here
     (meshes/*.obj, simple stand-in shapes). -->
<robot name="xarm_like">
  <material name="white"><color rgba="1 1 1 1"/></material>
  <material name="silver"><color rgba="0.75 0.75 0.75 1"/></material>

  <link name="link_base">
    <visual><geometry><mesh filename="meshes/base.obj"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="meshes/base.obj"/></geometry></collision>
    <inertial><origin xyz="0 0 0.09"/><mass value="2.7"/><inertia ixx="0.0049" ixy="0" ixz="0" iyy="0.0049" iyz="0" izz="0.0020"/></inertial>
  </link>
  <link name="link1">
    <visual><geometry><mesh filename="meshes/link1.obj"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="meshes/link1.obj"/></geometry></collision>
    <inertial><origin xyz="0 0.02 -0.01"/><mass value="2.3"/><inertia ixx="0.0057" ixy="0" ixz="0" iyy="0.0052" iyz="0" izz="0.0045"/></inertial>
  </link>
  <link name="link2">
    <visual><geometry><mesh filename="package://xarm_like/meshes/link2.obj"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="package://xarm_like/meshes/link2.obj"/></geometry></collision>
    <inertial><origin xyz="0.036 -0.17 0.0"/><mass value="2.2"/><inertia ixx="0.028" ixy="0" ixz="0" iyy="0.0048" iyz="0" izz="0.027"/></inertial>
  </link>
  <link name="link3">
    <visual><geometry><mesh filename="meshes/link3.obj"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="meshes/link3.obj"/></geometry></collision>
    <inertial><origin xyz="0.068 0.1 0.0"/><mass value="1.9"/><inertia ixx="0.006" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.005"/></inertial>
  </link>
  <link name="link4">
    <visual><geometry><mesh filename="meshes/link4.stl"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="meshes/link4.stl"/></geometry></collision>
    <inertial><origin xyz="0 -0.03 -0.06"/><mass value="1.3"/><inertia ixx="0.0035" ixy="0" ixz="0" iyy="0.0032" iyz="0" izz="0.0011"/></inertial>
  </link>
  <link name="link5">
    <visual><geometry><mesh filename="package://xarm_like/meshes/link5.stl"/></geometry><material name="white"/></visual>
    <collision><geometry><mesh filename="package://xarm_like/meshes/link5.stl"/></geometry></collision>
    <inertial><origin xyz="0.05 0.02 0.0"/><mass value="1.2"/><inertia ixx="0.0011" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.0023"/></inertial>
  </link>
  <link name="link6">
    <visual><geometry><mesh filename="meshes/link6.stl"/></geometry><material name="silver"/></visual>
    <collision><geometry><mesh filename="meshes/link6.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 -0.01"/><mass value="0.17"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial>
  </link>
  <link name="link_eef"/>

  <joint name="joint1" type="revolute">
    <parent link="link_base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.267" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="50.0" velocity="3.14"/>
    <dynamics damping="10.0" friction="1.0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.059" upper="2.0944" effort="50.0" velocity="3.14"/>
    <dynamics damping="10.0" friction="1.0"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.0535 -0.2845 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.927" upper="0.19198" effort="32.0" velocity="3.14"/>
    <dynamics damping="5.0" friction="1.0"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0775 0.3425 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="32.0" velocity="3.14"/>
    <dynamics damping="2.0" friction="1.0"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.69297" upper="3.141592653589793" effort="32.0" velocity="3.14"/>
    <dynamics damping="2.0" friction="1.0"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.076 0.097 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="20.0" velocity="3.14"/>
    <dynamics damping="1.0" friction="1.0"/>
  </joint>
  <joint name="joint_eef" type="fixed">
    <parent link="link6"/>
    <child link="link_eef"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <transmission name="tran1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="motor1">
      <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
      <mechanicalReduction>100</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="tran2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="motor2"><mechanicalReduction>reduction</mechanicalReduction></actuator>
  </transmission>
  <transmission name="tran3" type="pr2_mechanism_model/SimpleTransmission">
    <joint name="joint3"/>
    <actuator name="motor3"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>

  <gazebo reference="link1"><material>Gazebo/White</material><selfCollide>true</selfCollide></gazebo>
  <gazebo reference="link2"><material>Gazebo/White</material></gazebo>
  <gazebo reference="joint2"><provideFeedback>true</provideFeedback></gazebo>
  <gazebo>
    <plugin name="gazebo_ros_control" filename="libgazebo_ros_control.so">
      <robotNamespace>/xarm</robotNamespace>
      <robotSimType>gazebo_ros_control/DefaultRobotHWSim</robotSimType>
    </plugin>
  </gazebo>
</robot>
