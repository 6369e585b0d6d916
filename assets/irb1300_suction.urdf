<?xml version="1.0"?>
<robot name="irb1300_suction">
  <material name="abb_orange"><color rgba="0.93 0.45 0.10 1"/></material>
  <material name="grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="cup"><color rgba="0.10 0.10 0.12 1"/></material>
  <link name="base">
    <inertial><origin xyz="0 0 0.06" rpy="0.00000 0.00000 0.00000"/><mass value="25.0"/><inertia ixx="0.092500" iyy="0.092500" izz="0.125000" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 0.0600" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.1000" length="0.1200"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0.0000 0.0000 0.0600" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.1000" length="0.1200"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0 0.09" rpy="0.00000 0.00000 0.00000"/><mass value="14.0"/><inertia ixx="0.063088" iyy="0.063088" izz="0.050575" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 0.0900" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0850" length="0.1800"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="0.0000 0.0000 0.0900" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0850" length="0.1800"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial><origin xyz="0 0 0.21" rpy="0.00000 0.00000 0.00000"/><mass value="9.0"/><inertia ixx="0.139800" iyy="0.138375" izz="0.013575" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 0.2100" rpy="0.00000 0.00000 0.00000"/><geometry><box size="0.0900 0.1000 0.4200"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="0.0000 0.0000 0.2100" rpy="0.00000 0.00000 0.00000"/><geometry><box size="0.0900 0.1000 0.4200"/></geometry></collision>
  </link>
  <link name="link3">
    <inertial><origin xyz="0.06 0 0.02" rpy="0.00000 0.00000 0.00000"/><mass value="6.0"/><inertia ixx="0.010000" iyy="0.025000" izz="0.025000" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0600 0.0000 0.0200" rpy="0.00000 0.00000 0.00000"/><geometry><box size="0.2000 0.1000 0.1000"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="0.0600 0.0000 0.0200" rpy="0.00000 0.00000 0.00000"/><geometry><box size="0.2000 0.1000 0.1000"/></geometry></collision>
  </link>
  <link name="link4">
    <inertial><origin xyz="0.15000000000000002 0 0" rpy="0.00000 1.57080 0.00000"/><mass value="3.5"/><inertia ixx="0.027650" iyy="0.027650" izz="0.002800" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.1500 0.0000 0.0000" rpy="0.00000 1.57080 0.00000"/><geometry><cylinder radius="0.0400" length="0.3000"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="0.1500 0.0000 0.0000" rpy="0.00000 1.57080 0.00000"/><geometry><cylinder radius="0.0400" length="0.3000"/></geometry></collision>
  </link>
  <link name="link5">
    <inertial><origin xyz="0.02 0 0" rpy="1.57080 0.00000 0.00000"/><mass value="1.5"/><inertia ixx="0.001072" iyy="0.001072" izz="0.000919" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0200 0.0000 0.0000" rpy="1.57080 0.00000 0.00000"/><geometry><cylinder radius="0.0350" length="0.0700"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="0.0200 0.0000 0.0000" rpy="1.57080 0.00000 0.00000"/><geometry><cylinder radius="0.0350" length="0.0700"/></geometry></collision>
  </link>
  <link name="link6">
    <inertial><origin xyz="0.01 0 0" rpy="0.00000 1.57080 0.00000"/><mass value="0.3"/><inertia ixx="0.000087" iyy="0.000087" izz="0.000154" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0100 0.0000 0.0000" rpy="0.00000 1.57080 0.00000"/><geometry><cylinder radius="0.0320" length="0.0200"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="0.0100 0.0000 0.0000" rpy="0.00000 1.57080 0.00000"/><geometry><cylinder radius="0.0320" length="0.0200"/></geometry></collision>
  </link>
  <joint name="A1" type="revolute"><parent link="base"/><child link="link1"/><origin xyz="0 0 0.12"/><axis xyz="0 0 1"/><limit lower="-3.14159" upper="3.14159" effort="200" velocity="4.0143"/><dynamics damping="1.0" friction="0.1"/></joint>
  <joint name="A2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.18"/><axis xyz="0 1 0"/><limit lower="-1.74533" upper="2.26893" effort="200" velocity="3.9270"/><dynamics damping="1.0" friction="0.1"/></joint>
  <joint name="A3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0 0 0.42"/><axis xyz="0 1 0"/><limit lower="-3.66519" upper="1.13446" effort="200" velocity="4.0143"/><dynamics damping="1.0" friction="0.1"/></joint>
  <joint name="A4" type="revolute"><parent link="link3"/><child link="link4"/><origin xyz="0.16 0 0.04"/><axis xyz="1 0 0"/><limit lower="-4.01426" upper="4.01426" effort="200" velocity="7.5922"/><dynamics damping="1.0" friction="0.1"/></joint>
  <joint name="A5" type="revolute"><parent link="link4"/><child link="link5"/><origin xyz="0.30000000000000004 0 0"/><axis xyz="0 1 0"/><limit lower="-2.26893" upper="2.26893" effort="200" velocity="8.2903"/><dynamics damping="1.0" friction="0.1"/></joint>
  <joint name="A6" type="revolute"><parent link="link5"/><child link="link6"/><origin xyz="0.08 0 0"/><axis xyz="1 0 0"/><limit lower="-6.98132" upper="6.98132" effort="200" velocity="10.4720"/><dynamics damping="1.0" friction="0.1"/></joint>
  <link name="tool">
    <inertial><origin xyz="0.055 0 0" rpy="0.00000 1.57080 0.00000"/><mass value="1.2"/><inertia ixx="0.001480" iyy="0.001480" izz="0.000540" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0550 0.0000 0.0000" rpy="0.00000 1.57080 0.00000"/><geometry><cylinder radius="0.0300" length="0.1100"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0.0550 0.0000 0.0000" rpy="0.00000 1.57080 0.00000"/><geometry><cylinder radius="0.0300" length="0.1100"/></geometry></collision>
    <visual><origin xyz="0.1150 0.0000 0.0000" rpy="0.00000 0.00000 0.00000"/><geometry><box size="0.0200 0.1200 0.1200"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0.1150 0.0000 0.0000" rpy="0.00000 0.00000 0.00000"/><geometry><box size="0.0200 0.1200 0.1200"/></geometry></collision>
  </link>
  <joint name="tool_mount" type="fixed"><parent link="link6"/><child link="tool"/><origin xyz="0.0000 0.0000 0.0000" rpy="0.00000 0.00000 0.00000"/></joint>
  <link name="tool0"><inertial><mass value="0.001"/><inertia ixx="1e-7" iyy="1e-7" izz="1e-7" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tool0_frame" type="fixed"><parent link="tool"/><child link="tool0"/><origin xyz="0.1500 0.0000 0.0000" rpy="0.00000 1.57080 0.00000"/></joint>
  <link name="cup0">
    <inertial><origin xyz="0 0 -0.015" rpy="0.00000 0.00000 0.00000"/><mass value="0.01"/><inertia ixx="0.000001" iyy="0.000001" izz="0.000001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 -0.0150" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0120" length="0.0300"/></geometry><material name="cup"/></visual>
  </link>
  <joint name="cup0_mount" type="fixed"><parent link="tool0"/><child link="cup0"/><origin xyz="-0.0400 -0.0400 0.0000" rpy="0.00000 0.00000 0.00000"/></joint>
  <link name="cup1">
    <inertial><origin xyz="0 0 -0.015" rpy="0.00000 0.00000 0.00000"/><mass value="0.01"/><inertia ixx="0.000001" iyy="0.000001" izz="0.000001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 -0.0150" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0120" length="0.0300"/></geometry><material name="cup"/></visual>
  </link>
  <joint name="cup1_mount" type="fixed"><parent link="tool0"/><child link="cup1"/><origin xyz="-0.0400 0.0000 0.0000" rpy="0.00000 0.00000 0.00000"/></joint>
  <link name="cup2">
    <inertial><origin xyz="0 0 -0.015" rpy="0.00000 0.00000 0.00000"/><mass value="0.01"/><inertia ixx="0.000001" iyy="0.000001" izz="0.000001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 -0.0150" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0120" length="0.0300"/></geometry><material name="cup"/></visual>
  </link>
  <joint name="cup2_mount" type="fixed"><parent link="tool0"/><child link="cup2"/><origin xyz="-0.0400 0.0400 0.0000" rpy="0.00000 0.00000 0.00000"/></joint>
  <link name="cup3">
    <inertial><origin xyz="0 0 -0.015" rpy="0.00000 0.00000 0.00000"/><mass value="0.01"/><inertia ixx="0.000001" iyy="0.000001" izz="0.000001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 -0.0150" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0120" length="0.0300"/></geometry><material name="cup"/></visual>
  </link>
  <joint name="cup3_mount" type="fixed"><parent link="tool0"/><child link="cup3"/><origin xyz="0.0000 -0.0400 0.0000" rpy="0.00000 0.00000 0.00000"/></joint>
  <link name="cup4">
    <inertial><origin xyz="0 0 -0.015" rpy="0.00000 0.00000 0.00000"/><mass value="0.01"/><inertia ixx="0.000001" iyy="0.000001" izz="0.000001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 -0.0150" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0120" length="0.0300"/></geometry><material name="cup"/></visual>
  </link>
  <joint name="cup4_mount" type="fixed"><parent link="tool0"/><child link="cup4"/><origin xyz="0.0000 0.0000 0.0000" rpy="0.00000 0.00000 0.00000"/></joint>
  <link name="cup5">
    <inertial><origin xyz="0 0 -0.015" rpy="0.00000 0.00000 0.00000"/><mass value="0.01"/><inertia ixx="0.000001" iyy="0.000001" izz="0.000001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 -0.0150" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0120" length="0.0300"/></geometry><material name="cup"/></visual>
  </link>
  <joint name="cup5_mount" type="fixed"><parent link="tool0"/><child link="cup5"/><origin xyz="0.0000 0.0400 0.0000" rpy="0.00000 0.00000 0.00000"/></joint>
  <link name="cup6">
    <inertial><origin xyz="0 0 -0.015" rpy="0.00000 0.00000 0.00000"/><mass value="0.01"/><inertia ixx="0.000001" iyy="0.000001" izz="0.000001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 -0.0150" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0120" length="0.0300"/></geometry><material name="cup"/></visual>
  </link>
  <joint name="cup6_mount" type="fixed"><parent link="tool0"/><child link="cup6"/><origin xyz="0.0400 -0.0400 0.0000" rpy="0.00000 0.00000 0.00000"/></joint>
  <link name="cup7">
    <inertial><origin xyz="0 0 -0.015" rpy="0.00000 0.00000 0.00000"/><mass value="0.01"/><inertia ixx="0.000001" iyy="0.000001" izz="0.000001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 -0.0150" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0120" length="0.0300"/></geometry><material name="cup"/></visual>
  </link>
  <joint name="cup7_mount" type="fixed"><parent link="tool0"/><child link="cup7"/><origin xyz="0.0400 0.0000 0.0000" rpy="0.00000 0.00000 0.00000"/></joint>
  <link name="cup8">
    <inertial><origin xyz="0 0 -0.015" rpy="0.00000 0.00000 0.00000"/><mass value="0.01"/><inertia ixx="0.000001" iyy="0.000001" izz="0.000001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.0000 0.0000 -0.0150" rpy="0.00000 0.00000 0.00000"/><geometry><cylinder radius="0.0120" length="0.0300"/></geometry><material name="cup"/></visual>
  </link>
  <joint name="cup8_mount" type="fixed"><parent link="tool0"/><child link="cup8"/><origin xyz="0.0400 0.0400 0.0000" rpy="0.00000 0.00000 0.00000"/></joint>
</robot>
