<?xml version="1.0"?>
<!-- A laundry basket: an open box 0.40 x 0.40 m outside, 0.10 m tall, walls 12 mm, floor 10 mm
     (inner region 0.376 x 0.376 m, rim at z = 0.10). Origin: the centre of its footprint. -->
<robot name="basket">
  <material name="wicker"><color rgba="0.62 0.45 0.27 1"/></material>
  <link name="basket">
    <inertial><origin xyz="0 0 0.04"/><mass value="1.0"/>
      <inertia ixx="0.01417" iyy="0.01417" izz="0.02667" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.005"/><geometry><box size="0.40 0.40 0.01"/></geometry><material name="wicker"/></visual>
    <collision><origin xyz="0 0 0.005"/><geometry><box size="0.40 0.40 0.01"/></geometry></collision>
    <visual><origin xyz="0.194 0 0.055"/><geometry><box size="0.012 0.40 0.09"/></geometry><material name="wicker"/></visual>
    <collision><origin xyz="0.194 0 0.055"/><geometry><box size="0.012 0.40 0.09"/></geometry></collision>
    <visual><origin xyz="-0.194 0 0.055"/><geometry><box size="0.012 0.40 0.09"/></geometry><material name="wicker"/></visual>
    <collision><origin xyz="-0.194 0 0.055"/><geometry><box size="0.012 0.40 0.09"/></geometry></collision>
    <visual><origin xyz="0 0.194 0.055"/><geometry><box size="0.376 0.012 0.09"/></geometry><material name="wicker"/></visual>
    <collision><origin xyz="0 0.194 0.055"/><geometry><box size="0.376 0.012 0.09"/></geometry></collision>
    <visual><origin xyz="0 -0.194 0.055"/><geometry><box size="0.376 0.012 0.09"/></geometry><material name="wicker"/></visual>
    <collision><origin xyz="0 -0.194 0.055"/><geometry><box size="0.376 0.012 0.09"/></geometry></collision>
    <contact><lateral_friction value="0.8"/></contact>
  </link>
</robot>
