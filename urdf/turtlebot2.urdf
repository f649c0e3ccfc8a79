<?xml version="1.0"?>
<!-- TurtleBot-2 (Kobuki base) from primitive shapes, with the figures of the public
     turtlebot_description / kobuki_description files. Frame: REP-103, the root frame lies
     on the floor under the centre of the base, x forward, z up. -->
<robot name="turtlebot2">
  <material name="base_grey"><color rgba="0.22 0.22 0.24 1"/></material>
  <material name="bumper"><color rgba="0.10 0.10 0.11 1"/></material>
  <material name="plate"><color rgba="0.12 0.12 0.12 1"/></material>
  <material name="pole"><color rgba="0.78 0.78 0.80 1"/></material>
  <material name="wheel"><color rgba="0.05 0.05 0.05 1"/></material>
  <material name="kinect"><color rgba="0.03 0.03 0.03 1"/></material>
  <material name="led"><color rgba="0.10 0.75 0.20 1"/></material>

  <!-- Kobuki base: radius 0.176 m, top 0.12 m above the floor, 2.4 kg; the centre of mass
       1 cm behind the axle, so the base leans on its back caster. -->
  <link name="base_link">
    <inertial>
      <origin xyz="-0.01 0 0.07"/>
      <mass value="2.4"/>
      <inertia ixx="0.0206" ixy="0" ixz="0" iyy="0.0206" iyz="0" izz="0.0372"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.07"/>
      <geometry><cylinder radius="0.176" length="0.10"/></geometry>
      <material name="base_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.04"/>
      <geometry><cylinder radius="0.178" length="0.035"/></geometry>
      <material name="bumper"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.07"/>
      <geometry><cylinder radius="0.176" length="0.10"/></geometry>
    </collision>
    <!-- Plates at 0.14, 0.20 and 0.41 m. -->
    <visual>
      <origin xyz="0 0 0.14"/>
      <geometry><cylinder radius="0.17" length="0.008"/></geometry>
      <material name="plate"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.20"/>
      <geometry><cylinder radius="0.17" length="0.008"/></geometry>
      <material name="plate"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.41"/>
      <geometry><cylinder radius="0.17" length="0.008"/></geometry>
      <material name="plate"/>
    </visual>
    <!-- Poles: short ones between the lower plates, long ones up to the top plate, in an
         uneven pattern (two at the front, three at the back) so the heading reads from
         behind. -->
    <visual>
      <origin xyz="0.06 0.104 0.17"/>
      <geometry><cylinder radius="0.006" length="0.06"/></geometry>
      <material name="pole"/>
    </visual>
    <visual>
      <origin xyz="0.06 -0.104 0.17"/>
      <geometry><cylinder radius="0.006" length="0.06"/></geometry>
      <material name="pole"/>
    </visual>
    <visual>
      <origin xyz="-0.12 0 0.17"/>
      <geometry><cylinder radius="0.006" length="0.06"/></geometry>
      <material name="pole"/>
    </visual>
    <visual>
      <origin xyz="0.06 0.104 0.305"/>
      <geometry><cylinder radius="0.006" length="0.21"/></geometry>
      <material name="pole"/>
    </visual>
    <visual>
      <origin xyz="0.06 -0.104 0.305"/>
      <geometry><cylinder radius="0.006" length="0.21"/></geometry>
      <material name="pole"/>
    </visual>
    <visual>
      <origin xyz="-0.085 0.125 0.305"/>
      <geometry><cylinder radius="0.006" length="0.21"/></geometry>
      <material name="pole"/>
    </visual>
    <visual>
      <origin xyz="-0.085 -0.125 0.305"/>
      <geometry><cylinder radius="0.006" length="0.21"/></geometry>
      <material name="pole"/>
    </visual>
    <visual>
      <origin xyz="-0.15 0 0.305"/>
      <geometry><cylinder radius="0.006" length="0.21"/></geometry>
      <material name="pole"/>
    </visual>
    <!-- Kinect-like bar (0.073 x 0.278 x 0.073 m) under the top plate; its lens, the
         camera frame, sits at x = -0.087 m, z = 0.297 m on its front face. -->
    <visual>
      <origin xyz="-0.1285 0 0.297"/>
      <geometry><box size="0.073 0.278 0.073"/></geometry>
      <material name="kinect"/>
    </visual>
    <visual>
      <origin xyz="-0.1285 0 0.255"/>
      <geometry><box size="0.03 0.06 0.012"/></geometry>
      <material name="kinect"/>
    </visual>
    <!-- Status light at the back of the base top. -->
    <visual>
      <origin xyz="-0.14 0.05 0.121"/>
      <geometry><box size="0.02 0.04 0.004"/></geometry>
      <material name="led"/>
    </visual>
  </link>

  <!-- Drive wheels: radius 0.035 m, separation 0.230 m. Spheres for contact (a clean point
       contact rolls without chatter), cylinders for the eye. -->
  <link name="wheel_left_link">
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="0.00004" ixy="0" ixz="0" iyy="0.00006" iyz="0" izz="0.00004"/>
    </inertial>
    <visual>
      <origin rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.035" length="0.0206"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
    <contact><lateral_friction value="1.0"/><rolling_friction value="0"/><spinning_friction value="0"/></contact>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0 0.115 0.035"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="wheel_right_link">
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="0.00004" ixy="0" ixz="0" iyy="0.00006" iyz="0" izz="0.00004"/>
    </inertial>
    <visual>
      <origin rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.035" length="0.0206"/></geometry>
      <material name="wheel"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
    <contact><lateral_friction value="1.0"/><rolling_friction value="0"/><spinning_friction value="0"/></contact>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0 -0.115 0.035"/>
    <axis xyz="0 1 0"/>
  </joint>

  <!-- Front and back casters: no friction, so only the drive wheels steer; 1 mm clear of
       the floor, so the wheels carry the weight (the Kobuki's wheel springs do this). -->
  <link name="caster_front_link">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/>
    </inertial>
    <collision>
      <geometry><sphere radius="0.017"/></geometry>
    </collision>
    <contact><lateral_friction value="0"/><rolling_friction value="0"/><spinning_friction value="0"/></contact>
  </link>
  <joint name="caster_front_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_front_link"/>
    <origin xyz="0.115 0 0.018"/>
  </joint>

  <link name="caster_back_link">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/>
    </inertial>
    <collision>
      <geometry><sphere radius="0.017"/></geometry>
    </collision>
    <contact><lateral_friction value="0"/><rolling_friction value="0"/><spinning_friction value="0"/></contact>
  </link>
  <joint name="caster_back_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_back_link"/>
    <origin xyz="-0.135 0 0.018"/>
  </joint>
</robot>
