<?xml version="1.0"?>
<!-- A coffee cup: a cylinder 8 cm across and 10 cm high with a solid handle tab on its local +x side.
     Link origin = centre of the cylinder (also the centre of mass, so the base pose pybullet reports is the
     cylinder centre; the cup's bottom is 5 cm below it). Handle: 1.4 cm thick (local y), 3 cm long (radial),
     7.5 cm high (from 3 cm below the centre up to 0.5 cm below the rim), its outer face 6.7 cm from the axis. Mass 0.25 kg; friction 1.2, small spinning friction. -->
<robot name="coffee_cup">
  <material name="ceramic"><color rgba="0.93 0.93 0.90 1"/></material>
  <material name="band"><color rgba="0.75 0.20 0.15 1"/></material>
  <link name="cup">
    <contact>
      <lateral_friction value="1.2"/>
      <spinning_friction value="0.002"/>
      <rolling_friction value="0.0"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="3.2e-4" iyy="3.4e-4" izz="2.3e-4" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><geometry><cylinder radius="0.04" length="0.10"/></geometry><material name="ceramic"/></visual>
    <visual><origin xyz="0 0 0.035"/><geometry><cylinder radius="0.0405" length="0.012"/></geometry><material name="band"/></visual>
    <visual><origin xyz="0.052 0 0.0075"/><geometry><box size="0.03 0.014 0.075"/></geometry><material name="band"/></visual>
    <collision><geometry><cylinder radius="0.04" length="0.10"/></geometry></collision>
    <collision><origin xyz="0.052 0 0.0075"/><geometry><box size="0.03 0.014 0.075"/></geometry></collision>
  </link>
</robot>
