<?xml version="1.0"?>
<!-- A flat-blade screwdriver lying on the table: a 10 cm plastic handle and a 10 cm steel shaft,
     modelled for graspsim. 120 g, the centre of mass in the handle, 3.5 cm from the middle. -->
<robot name="screwdriver">
  <material name="handle"><color rgba="0.85 0.2 0.15 1"/></material>
  <link name="screwdriver">
    <inertial><origin xyz="-0.035 0 0.014"/><mass value="0.12"/>
      <inertia ixx="1.2e-5" iyy="2.6e-4" izz="2.6e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="-0.05 0 0.014" rpy="0 1.5708 0"/><geometry><cylinder radius="0.014" length="0.1"/></geometry><material name="handle"/></visual>
    <collision><origin xyz="-0.05 0 0.014" rpy="0 1.5708 0"/><geometry><cylinder radius="0.014" length="0.1"/></geometry></collision>
    <collision><origin xyz="0.05 0 0.014" rpy="0 1.5708 0"/><geometry><cylinder radius="0.003" length="0.1"/></geometry></collision>
  </link>
</robot>
