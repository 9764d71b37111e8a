<?xml version="1.0"?>
<!-- A kitchen table: 0.60 m deep (x), 1.20 m wide (y), top surface at 0.72 m. Origin: floor below the top's centre. -->
<robot name="table">
  <material name="wood"><color rgba="0.72 0.55 0.38 1"/></material>
  <material name="leg"><color rgba="0.35 0.30 0.28 1"/></material>
  <link name="top">
    <inertial><origin xyz="0 0 0.70"/><mass value="20"/>
      <inertia ixx="2.40" iyy="0.60" izz="3.00" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.70"/><geometry><box size="0.60 1.20 0.04"/></geometry><material name="wood"/></visual>
    <collision><origin xyz="0 0 0.70"/><geometry><box size="0.60 1.20 0.04"/></geometry></collision>
    <visual><origin xyz="0.26 0.56 0.34"/><geometry><box size="0.05 0.05 0.68"/></geometry><material name="leg"/></visual>
    <visual><origin xyz="0.26 -0.56 0.34"/><geometry><box size="0.05 0.05 0.68"/></geometry><material name="leg"/></visual>
    <visual><origin xyz="-0.26 0.56 0.34"/><geometry><box size="0.05 0.05 0.68"/></geometry><material name="leg"/></visual>
    <visual><origin xyz="-0.26 -0.56 0.34"/><geometry><box size="0.05 0.05 0.68"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0.26 0.56 0.34"/><geometry><box size="0.05 0.05 0.68"/></geometry></collision>
    <collision><origin xyz="0.26 -0.56 0.34"/><geometry><box size="0.05 0.05 0.68"/></geometry></collision>
    <collision><origin xyz="-0.26 0.56 0.34"/><geometry><box size="0.05 0.05 0.68"/></geometry></collision>
    <collision><origin xyz="-0.26 -0.56 0.34"/><geometry><box size="0.05 0.05 0.68"/></geometry></collision>
  </link>
</robot>
