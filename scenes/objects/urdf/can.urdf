<?xml version="1.0"?>
<!-- A soda can: one cylinder primitive. -->
<robot name="can">
  <material name="can_red"><color rgba="0.78 0.1 0.12 1"/></material>
  <link name="can">
    <inertial><mass value="0.35"/><inertia ixx="4e-4" iyy="4e-4" izz="2e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><cylinder radius="0.033" length="0.115"/></geometry><material name="can_red"/></visual>
    <collision><geometry><cylinder radius="0.033" length="0.115"/></geometry></collision>
  </link>
</robot>
