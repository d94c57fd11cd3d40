<?xml version="1.0"?>
<!--
  TurtleBot 2 / Kobuki class differential-drive base with a Kinect mount (apfnav).

  Frames: base_link origin on the floor midway between the wheel contact points,
  x forward, y left, z up (REP 103). Geometry after the Kobuki datasheet:
  wheel radius 0.035 m, wheel separation 0.230 m, body radius 0.178 m;
  the Kinect sits on a mast, its camera_link 0.30 m above the floor, facing forward.

  Inertias are those of the solid primitives (cylinder: Ixx = Iyy = m(3r^2 + h^2)/12,
  Izz = m r^2 / 2; box: Ixx = m(y^2 + z^2)/12 ...), masses close to the real robot
  (about 4.7 kg in all with the plate and the Kinect).
-->
<robot name="kobuki_apfnav">
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="black"><color rgba="0.05 0.05 0.05 1"/></material>

  <!-- Body: cylinder r 0.178, from 0.015 m to 0.105 m above the floor. -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="3.6"/>
      <!-- m = 3.6, r = 0.178, h = 0.09: Ixx = Iyy = 3.6(3*0.031684 + 0.0081)/12, Izz = 3.6*0.031684/2 -->
      <inertia ixx="0.030946" ixy="0" ixz="0" iyy="0.030946" iyz="0" izz="0.057031"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.178" length="0.09"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.178" length="0.09"/></geometry>
    </collision>
  </link>

  <!-- Drive wheels: r 0.035, width 0.021, axle 0.035 m above the floor, 0.230 m apart. -->
  <link name="wheel_left_link">
    <inertial>
      <mass value="0.1"/>
      <!-- about the axle (local z): Izz = m r^2 / 2; across: m(3r^2 + w^2)/12 -->
      <inertia ixx="0.0000343" ixy="0" ixz="0" iyy="0.0000343" iyz="0" izz="0.00006125"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.035" length="0.021"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <geometry><cylinder radius="0.035" length="0.021"/></geometry>
    </collision>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0 0.115 0.035" rpy="-1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="wheel_right_link">
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="0.0000343" ixy="0" ixz="0" iyy="0.0000343" iyz="0" izz="0.00006125"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.035" length="0.021"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <geometry><cylinder radius="0.035" length="0.021"/></geometry>
    </collision>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0 -0.115 0.035" rpy="-1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- Low-friction casters (friction set to ~0 by the simulator): spheres r 0.0175. -->
  <link name="caster_front_link">
    <inertial>
      <mass value="0.01"/>
      <!-- solid sphere: 2 m r^2 / 5 -->
      <inertia ixx="0.000001225" ixy="0" ixz="0" iyy="0.000001225" iyz="0" izz="0.000001225"/>
    </inertial>
    <collision><geometry><sphere radius="0.0175"/></geometry></collision>
  </link>
  <joint name="caster_front_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_front_link"/>
    <origin xyz="0.115 0 0.0175" rpy="0 0 0"/>
  </joint>
  <link name="caster_back_link">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="0.000001225" ixy="0" ixz="0" iyy="0.000001225" iyz="0" izz="0.000001225"/>
    </inertial>
    <collision><geometry><sphere radius="0.0175"/></geometry></collision>
  </link>
  <joint name="caster_back_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_back_link"/>
    <origin xyz="-0.135 0 0.0175" rpy="0 0 0"/>
  </joint>

  <!-- Plate (0.25 m) on a mast, carrying the Kinect; plate + mast 0.6 kg. -->
  <link name="plate_link">
    <inertial>
      <mass value="0.6"/>
      <!-- disc r 0.15, t 0.01, m 0.6 (mast mass lumped in) -->
      <inertia ixx="0.003380" ixy="0" ixz="0" iyy="0.003380" iyz="0" izz="0.00675"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.15" length="0.01"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <!-- mast down to the body top (0.105 m) -->
      <origin xyz="0 0 -0.0725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.01" length="0.145"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><cylinder radius="0.15" length="0.01"/></geometry></collision>
  </link>
  <joint name="plate_joint" type="fixed">
    <parent link="base_link"/>
    <child link="plate_link"/>
    <origin xyz="-0.03 0 0.25" rpy="0 0 0"/>
  </joint>
  <!-- Kinect v1: body 0.07 x 0.28 x 0.04 on the plate; camera_link is the depth
       camera origin (x forward, y left, z up) at 0.30 m, on the sensor's front face. -->
  <link name="kinect_link">
    <inertial>
      <mass value="0.3"/>
      <!-- box 0.07 x 0.28 x 0.04 -->
      <inertia ixx="0.0020" ixy="0" ixz="0" iyy="0.0001625" iyz="0" izz="0.0020825"/>
    </inertial>
    <visual>
      <geometry><box size="0.07 0.28 0.04"/></geometry>
      <material name="black"/>
    </visual>
    <collision><geometry><box size="0.07 0.28 0.04"/></geometry></collision>
  </link>
  <joint name="kinect_joint" type="fixed">
    <parent link="base_link"/>
    <child link="kinect_link"/>
    <origin xyz="0.015 0 0.285" rpy="0 0 0"/>
  </joint>
  <link name="camera_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/>
    </inertial>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/>
    <child link="camera_link"/>
    <origin xyz="0.05 0 0.30" rpy="0 0 0"/>
  </joint>
</robot>
