<?xml version="1.0"?>
<!-- A coaster: a cork disc 12 cm across and 6 mm thick. Link origin = disc centre (centre of mass); its top
     surface is 3 mm above the origin. Mass 0.08 kg; friction 1.0. -->
<robot name="coaster">
  <material name="cork"><color rgba="0.30 0.18 0.10 1"/></material>
  <link name="coaster">
    <contact>
      <lateral_friction value="1.0"/>
      <spinning_friction value="0.002"/>
      <rolling_friction value="0.0"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="7.2e-5" iyy="7.2e-5" izz="1.44e-4" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><geometry><cylinder radius="0.06" length="0.006"/></geometry><material name="cork"/></visual>
    <collision><geometry><cylinder radius="0.06" length="0.006"/></geometry></collision>
  </link>
</robot>
