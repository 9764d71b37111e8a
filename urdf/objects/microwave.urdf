<?xml version="1.0"?>
<!-- A countertop microwave: a hollow box body 0.32 m deep (x), 0.42 m wide (y), 0.26 m tall, its front
     face at x = -0.16 (facing the robot when yaw = 0), a control panel on the left (+y) of the front and
     a door hinged on the right (-y) vertical edge (the robot's right arm side). Joint "door_hinge" turns
     about +z, so a positive angle swings the door's free edge toward -x (toward the robot); 0 = closed,
     limit 110 deg. A vertical handle bar (r = 12 mm, 0.16 m long) stands 40 mm proud of the door, 30 mm
     from its free edge. Origin: the centre of the footprint on the table. The hinge has a little damping;
     the task adds joint friction (a zero-velocity motor) so that the door stays where it is left. -->
<robot name="microwave">
  <material name="shell"><color rgba="0.86 0.86 0.84 1"/></material>
  <material name="panel"><color rgba="0.18 0.18 0.20 1"/></material>
  <material name="glass"><color rgba="0.10 0.12 0.14 1"/></material>
  <material name="steel"><color rgba="0.75 0.76 0.78 1"/></material>

  <link name="body">
    <inertial><origin xyz="0 0 0.13"/><mass value="10.0"/>
      <inertia ixx="0.2033" iyy="0.1417" izz="0.2323" ixy="0" ixz="0" iyz="0"/></inertial>
    <!-- bottom, top, back, right wall, control-panel block (left) -->
    <visual><origin xyz="0 0 0.0075"/><geometry><box size="0.32 0.42 0.015"/></geometry><material name="shell"/></visual>
    <collision><origin xyz="0 0 0.0075"/><geometry><box size="0.32 0.42 0.015"/></geometry></collision>
    <visual><origin xyz="0 0 0.2525"/><geometry><box size="0.32 0.42 0.015"/></geometry><material name="shell"/></visual>
    <collision><origin xyz="0 0 0.2525"/><geometry><box size="0.32 0.42 0.015"/></geometry></collision>
    <visual><origin xyz="0.1525 0 0.13"/><geometry><box size="0.015 0.42 0.23"/></geometry><material name="shell"/></visual>
    <collision><origin xyz="0.1525 0 0.13"/><geometry><box size="0.015 0.42 0.23"/></geometry></collision>
    <visual><origin xyz="-0.0075 -0.2025 0.13"/><geometry><box size="0.305 0.015 0.23"/></geometry><material name="shell"/></visual>
    <collision><origin xyz="-0.0075 -0.2025 0.13"/><geometry><box size="0.305 0.015 0.23"/></geometry></collision>
    <visual><origin xyz="-0.0075 0.1525 0.13"/><geometry><box size="0.305 0.115 0.23"/></geometry><material name="shell"/></visual>
    <collision><origin xyz="-0.0075 0.1525 0.13"/><geometry><box size="0.305 0.115 0.23"/></geometry></collision>
    <!-- the panel's face (visual only) -->
    <visual><origin xyz="-0.161 0.1525 0.13"/><geometry><box size="0.002 0.09 0.20"/></geometry><material name="panel"/></visual>
    <contact><lateral_friction value="0.8"/></contact>
  </link>

  <link name="door">
    <!-- door frame: on the hinge axis at mid-height; the slab spans y = 0 .. +0.30 -->
    <inertial><origin xyz="0 0.15 0"/><mass value="1.0"/>
      <inertia ixx="0.0123" iyy="0.004833" izz="0.007533" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0.15 0"/><geometry><box size="0.02 0.30 0.24"/></geometry><material name="shell"/></visual>
    <visual><origin xyz="-0.0105 0.14 0"/><geometry><box size="0.001 0.20 0.16"/></geometry><material name="glass"/></visual>
    <collision><origin xyz="0 0.15 0"/><geometry><box size="0.02 0.30 0.24"/></geometry></collision>
    <contact><lateral_friction value="1.0"/></contact>
  </link>

  <link name="handle">
    <!-- handle frame: the centre of the bar; the door's outer face is at x = +0.04 -->
    <inertial><origin xyz="0.01 0 0"/><mass value="0.1"/>
      <inertia ixx="0.0002181" iyy="0.0002433" izz="0.0000348" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><cylinder radius="0.012" length="0.16"/></geometry><material name="steel"/></visual>
    <collision><geometry><cylinder radius="0.012" length="0.16"/></geometry></collision>
    <visual><origin xyz="0.022 0 0.072"/><geometry><box size="0.036 0.02 0.016"/></geometry><material name="steel"/></visual>
    <collision><origin xyz="0.022 0 0.072"/><geometry><box size="0.036 0.02 0.016"/></geometry></collision>
    <visual><origin xyz="0.022 0 -0.072"/><geometry><box size="0.036 0.02 0.016"/></geometry><material name="steel"/></visual>
    <collision><origin xyz="0.022 0 -0.072"/><geometry><box size="0.036 0.02 0.016"/></geometry></collision>
    <contact><lateral_friction value="1.2"/><spinning_friction value="0.002"/></contact>
  </link>

  <joint name="door_hinge" type="revolute">
    <parent link="body"/><child link="door"/>
    <origin xyz="-0.172 -0.21 0.13"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.92" effort="20" velocity="3"/>
    <dynamics damping="0.2" friction="0.3"/>
  </joint>

  <joint name="handle_mount" type="fixed">
    <parent link="door"/><child link="handle"/>
    <origin xyz="-0.05 0.27 0"/>
  </joint>
</robot>
