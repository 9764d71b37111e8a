<?xml version="1.0"?>
<!-- A kettle: a cylindrical body (15 cm across, 18 cm high) with a lid knob and a spout on its local -x
     side, and a D-shaped side handle on its local +x side, as a second link (`handle`, fixed joint) so
     contacts with the handle are told apart from contacts with the body.
     Link origin of `body` = centre of the body cylinder (also the centre of mass of the whole kettle to
     within 1 cm; the bottom is 9 cm below it). Handle (in the body frame): a horizontal grip bar along x
     from 0.07 to 0.14 m, 1.8 cm thick (y) and 2.2 cm high, its centre 7.5 cm above the body centre; a rear
     post down from it at x = 0.131 m; a lower strut back to the body at z = -0.05 m. The loop inside is
     4.7 cm (x) by 10 cm (z), room for the gripper's fingers. Mass 0.9 + 0.12 kg; friction 1.2. -->
<robot name="kettle">
  <material name="steel"><color rgba="0.70 0.72 0.76 1"/></material>
  <material name="black"><color rgba="0.10 0.10 0.11 1"/></material>
  <link name="body">
    <contact>
      <lateral_friction value="1.0"/>
      <spinning_friction value="0.002"/>
      <rolling_friction value="0.0"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="3.7e-3" iyy="3.7e-3" izz="2.6e-3" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><geometry><cylinder radius="0.075" length="0.18"/></geometry><material name="steel"/></visual>
    <visual><origin xyz="0 0 0.0975"/><geometry><cylinder radius="0.02" length="0.015"/></geometry><material name="black"/></visual>
    <visual><origin xyz="-0.09 0 0.035" rpy="0 -0.9 0"/><geometry><box size="0.06 0.025 0.025"/></geometry><material name="steel"/></visual>
    <collision><geometry><cylinder radius="0.075" length="0.18"/></geometry></collision>
    <collision><origin xyz="-0.09 0 0.035" rpy="0 -0.9 0"/><geometry><box size="0.06 0.025 0.025"/></geometry></collision>
  </link>
  <link name="handle">
    <contact>
      <lateral_friction value="1.2"/>
      <spinning_friction value="0.002"/>
      <rolling_friction value="0.0"/>
    </contact>
    <inertial>
      <origin xyz="0.115 0 0.02"/>
      <mass value="0.12"/>
      <inertia ixx="1.6e-4" iyy="1.9e-4" izz="6.0e-5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0.105 0 0.075"/><geometry><box size="0.07 0.018 0.022"/></geometry><material name="black"/></visual>
    <visual><origin xyz="0.131 0 0.015"/><geometry><box size="0.018 0.018 0.12"/></geometry><material name="black"/></visual>
    <visual><origin xyz="0.101 0 -0.05"/><geometry><box size="0.058 0.018 0.018"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0.105 0 0.075"/><geometry><box size="0.07 0.018 0.022"/></geometry></collision>
    <collision><origin xyz="0.131 0 0.015"/><geometry><box size="0.018 0.018 0.12"/></geometry></collision>
    <collision><origin xyz="0.101 0 -0.05"/><geometry><box size="0.058 0.018 0.018"/></geometry></collision>
  </link>
  <joint name="handle_joint" type="fixed">
    <parent link="body"/><child link="handle"/>
    <origin xyz="0 0 0"/>
  </joint>
</robot>
