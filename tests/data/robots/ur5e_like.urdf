<?xml version="1.0"?>
<!-- A Universal Robots UR5e-like 6-DoF arm, written for the tests of torch_rwpo from the
     published standard DH parameters of the UR5e (d1 = 0.1625, a2 = -0.425, a3 = -0.3922,
     d4 = 0.1333, d5 = 0.0997, d6 = 0.0996 m; alpha1 = alpha4 = pi/2, alpha5 = -pi/2):
     joint i+1 sits at xyz = (a_i, 0, d_i), rpy = (alpha_i, 0, 0) of joint i's frame.
     Joint limits, velocity and torque limits are the UR5e's, masses its published link
     masses with rounded inertias. Laid out as a ROS 2 description ships: a base_link_inertia
     turned by pi, package:// meshes that are not here, a <ros2_control> block, a gazebo
     plugin, a flange and tool0, and an unlimited (continuous) last wrist joint. -->
<robot name="ur5e_like">
  <link name="base_link"/>
  <link name="base_link_inertia">
    <visual><origin rpy="0 0 3.141592653589793"/><geometry><mesh filename="package://ur_description/meshes/ur5e/visual/base.dae"/></geometry></visual>
    <collision><origin rpy="0 0 3.141592653589793"/><geometry><mesh filename="package://ur_description/meshes/ur5e/collision/base.stl"/></geometry></collision>
    <inertial><mass value="4.0"/><inertia ixx="0.0044" ixy="0" ixz="0" iyy="0.0044" iyz="0" izz="0.0072"/></inertial>
  </link>
  <link name="shoulder_link">
    <visual><origin rpy="0 0 3.141592653589793"/><geometry><mesh filename="package://ur_description/meshes/ur5e/visual/shoulder.dae"/></geometry></visual>
    <collision><origin rpy="0 0 3.141592653589793"/><geometry><mesh filename="package://ur_description/meshes/ur5e/collision/shoulder.stl"/></geometry></collision>
    <inertial><mass value="3.761"/><inertia ixx="0.0103" ixy="0" ixz="0" iyy="0.0103" iyz="0" izz="0.0067"/></inertial>
  </link>
  <link name="upper_arm_link">
    <visual><origin xyz="0 0 0.138" rpy="1.5707963267948966 0 -1.5707963267948966"/><geometry><mesh filename="package://ur_description/meshes/ur5e/visual/upperarm.dae"/></geometry></visual>
    <collision><origin xyz="0 0 0.138" rpy="1.5707963267948966 0 -1.5707963267948966"/><geometry><mesh filename="package://ur_description/meshes/ur5e/collision/upperarm.stl"/></geometry></collision>
    <inertial><origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/><mass value="8.058"/><inertia ixx="0.1339" ixy="0" ixz="0" iyy="0.1339" iyz="0" izz="0.0151"/></inertial>
  </link>
  <link name="forearm_link">
    <visual><origin xyz="0 0 0.007" rpy="1.5707963267948966 0 -1.5707963267948966"/><geometry><mesh filename="package://ur_description/meshes/ur5e/visual/forearm.dae"/></geometry></visual>
    <collision><origin xyz="0 0 0.007" rpy="1.5707963267948966 0 -1.5707963267948966"/><geometry><mesh filename="package://ur_description/meshes/ur5e/collision/forearm.stl"/></geometry></collision>
    <inertial><origin xyz="-0.1961 0 0.007" rpy="0 1.5707963267948966 0"/><mass value="2.846"/><inertia ixx="0.0312" ixy="0" ixz="0" iyy="0.0312" iyz="0" izz="0.004"/></inertial>
  </link>
  <link name="wrist_1_link">
    <visual><origin xyz="0 0 -0.127" rpy="1.5707963267948966 0 0"/><geometry><mesh filename="package://ur_description/meshes/ur5e/visual/wrist1.dae"/></geometry></visual>
    <inertial><mass value="1.37"/><inertia ixx="0.0026" ixy="0" ixz="0" iyy="0.0026" iyz="0" izz="0.0026"/></inertial>
  </link>
  <link name="wrist_2_link">
    <visual><origin xyz="0 0 -0.0997"/><geometry><mesh filename="package://ur_description/meshes/ur5e/visual/wrist2.dae"/></geometry></visual>
    <inertial><mass value="1.3"/><inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.0025"/></inertial>
  </link>
  <link name="wrist_3_link">
    <visual><origin xyz="0 0 -0.0989" rpy="1.5707963267948966 0 0"/><geometry><mesh filename="package://ur_description/meshes/ur5e/visual/wrist3.dae"/></geometry></visual>
    <inertial><origin xyz="0 0 -0.0229"/><mass value="0.365"/><inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0003"/></inertial>
  </link>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.14159"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0.1625" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.14159"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.14159"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.14159"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0 0.1333" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.14159"/>
  </joint>
  <joint name="wrist_3_joint" type="continuous">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.0997" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0.0996" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>

  <ros2_control name="ur5e_like" type="system">
    <hardware>
      <plugin>ur_robot_driver/URPositionHardwareInterface</plugin>
      <param name="robot_ip">192.168.56.101</param>
    </hardware>
    <joint name="shoulder_pan_joint">
      <command_interface name="position"/>
      <state_interface name="position"><param name="initial_value">0.0</param></state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="wrist_3_joint">
      <command_interface name="position"/>
      <state_interface name="position"/>
    </joint>
  </ros2_control>
  <gazebo>
    <plugin filename="libgz_ros2_control-system.so" name="gz_ros2_control::GazeboSimROS2ControlPlugin">
      <parameters>ur_controllers.yaml</parameters>
    </plugin>
  </gazebo>
</robot>
