<?xml version="1.0"?>
<!-- RABBIT: five-link planar biped with point feet (twistwalk, HZD slice).
     Torso, femurs and tibias exactly as in biped7.urdf (RABBIT parameters, Chevallereau et al.,
     IEEE CSM 23(5), 2003): same masses, inertias, lengths, joint placements and limits.
     No feet and no ankle joints: each tibia ends in a point foot, the fixed frame
     <side>_foot_point at the tibia's end (0.4 m below the knee, biped7's ankle position).
     Sagittal plane x forward, z up; every joint rotates about +y (positive = pitch forward).
     Four actuated joints: left/right hip, left/right knee. Total mass 32.0 kg. -->
<robot name="rabbit">
  <material name="torso_grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="left_blue"><color rgba="0.15 0.35 0.85 1"/></material>
  <material name="right_red"><color rgba="0.85 0.2 0.15 1"/></material>
  <material name="contact_black"><color rgba="0.05 0.05 0.05 1"/></material>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.24" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="1.33" ixy="0" ixz="0" iyy="1.33" iyz="0" izz="1.33"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.3125" rpy="0 0 0"/>
      <geometry><box size="0.08 0.14 0.625"/></geometry>
      <material name="torso_grey"/>
    </visual>
  </link>
  <link name="left_femur">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.47"/>
    </inertial>
    <visual>
      <origin xyz="0 0.08 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.4"/></geometry>
      <material name="left_blue"/>
    </visual>
  </link>
  <link name="left_tibia">
    <inertial>
      <origin xyz="0 0 -0.24" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.2"/>
    </inertial>
    <visual>
      <origin xyz="0 0.08 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.4"/></geometry>
      <material name="left_blue"/>
    </visual>
  </link>
  <joint name="left_hip" type="revolute">
    <parent link="torso"/>
    <child link="left_femur"/>
    <origin xyz="0 0 0.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="12"/>
  </joint>
  <joint name="left_knee" type="revolute">
    <parent link="left_femur"/>
    <child link="left_tibia"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="12"/>
  </joint>
  <link name="left_foot_point"/>
  <joint name="left_foot_point_fixed" type="fixed">
    <parent link="left_tibia"/>
    <child link="left_foot_point"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>
  <link name="right_femur">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.47"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.08 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.4"/></geometry>
      <material name="right_red"/>
    </visual>
  </link>
  <link name="right_tibia">
    <inertial>
      <origin xyz="0 0 -0.24" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.2"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.08 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.4"/></geometry>
      <material name="right_red"/>
    </visual>
  </link>
  <joint name="right_hip" type="revolute">
    <parent link="torso"/>
    <child link="right_femur"/>
    <origin xyz="0 0 0.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="12"/>
  </joint>
  <joint name="right_knee" type="revolute">
    <parent link="right_femur"/>
    <child link="right_tibia"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="12"/>
  </joint>
  <link name="right_foot_point"/>
  <joint name="right_foot_point_fixed" type="fixed">
    <parent link="right_tibia"/>
    <child link="right_foot_point"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>
</robot>
