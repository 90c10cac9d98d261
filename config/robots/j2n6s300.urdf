<?xml version="1.0"?>
<!--
  Kinova Jaco2, 6 DOF, non-spherical wrist (j2n6), as mounted on LRU2.

  Source of kinematics and inertials: Kinova's public ROS description
  (kinova_description/urdf/j2n6s300.xacro, kinova_inertial.xacro), as
  transcribed in the team kit's robot-parameters.md. Joint position limits of
  joints 2 and 3 and all velocity/effort limits: thesis Table 2.2
  (joint 2: 50°..310°, joint 3: 19°..341°; velocity ±(54, 84, 54, 108, 108,
  108) °/s; peak torque ±(29, 55, 29, 15.7, 15.7, 15.7) N m). Kinova's xacro
  limits joint 2 to 0.8203..5.4629 rad (47°..313°); Table 2.2 is stricter.
  LRU2 replaces the 3-finger hand with a docking interface of similar mass,
  so link6 keeps the hand's inertial. All joint axes are z of the child
  frame. Inertias are about the COM, off-diagonals 0.
-->
<robot name="j2n6s300">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.1255" rpy="0 0 0"/>
      <mass value="0.46784"/>
      <inertia ixx="9.51271e-4" ixy="0" ixz="0" iyy="9.51271e-4" iyz="0" izz="3.74272e-4"/>
    </inertial>
  </link>

  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.15675" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="29" velocity="0.9424777960769379"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.002 -0.0605" rpy="0 0 0"/>
      <mass value="0.7477"/>
      <inertia ixx="1.52032e-3" ixy="0" ixz="0" iyy="1.52032e-3" iyz="0" izz="5.9816e-4"/>
    </inertial>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.0016 -0.11875" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.8726646259971648" upper="5.410520681182422" effort="55" velocity="1.4660765716752369"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 -0.2065 -0.01" rpy="0 0 0"/>
      <mass value="0.99"/>
      <inertia ixx="1.05022e-2" ixy="0" ixz="0" iyy="7.92e-4" iyz="0" izz="1.05022e-2"/>
    </inertial>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -0.410 0" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.3316125578789226" upper="5.951572749300664" effort="29" velocity="0.9424777960769379"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0.081 -0.0086" rpy="0 0 0"/>
      <mass value="0.6763"/>
      <inertia ixx="1.42022e-3" ixy="0" ixz="0" iyy="3.04335e-4" iyz="0" izz="1.42022e-3"/>
    </inertial>
  </link>

  <joint name="joint4" type="continuous">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0.2073 -0.0114" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="15.7" velocity="1.8849555921538759"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.426367"/>
      <inertia ixx="7.735e-5" ixy="0" ixz="0" iyy="7.735e-5" iyz="0" izz="1.428e-4"/>
    </inertial>
  </link>

  <joint name="joint5" type="continuous">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="15.7" velocity="1.8849555921538759"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.426367"/>
      <inertia ixx="7.735e-5" ixy="0" ixz="0" iyy="7.735e-5" iyz="0" izz="1.428e-4"/>
    </inertial>
  </link>

  <joint name="joint6" type="continuous">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="15.7" velocity="1.8849555921538759"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.99"/>
      <inertia ixx="3.45324e-4" ixy="0" ixz="0" iyy="3.45324e-4" iyz="0" izz="5.816e-4"/>
    </inertial>
  </link>

  <joint name="ee_fixed" type="fixed">
    <parent link="link6"/>
    <child link="ee"/>
    <origin xyz="0 0 -0.16" rpy="3.141592653589793 0 1.5707963267948966"/>
  </joint>
  <link name="ee"/>
</robot>
