<?xml version="1.0"?>
<!-- A dumbbell lying along x: a bar (a cylinder turned by its origin) between two balls. -->
<robot name="dumbbell">
  <material name="iron"><color rgba="0.35 0.36 0.4 1"/></material>
  <link name="dumbbell">
    <inertial><origin xyz="0 0 0.022"/><mass value="0.3"/><inertia ixx="1e-4" iyy="5e-4" izz="5e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.022" rpy="0 1.5708 0"/><geometry><cylinder radius="0.011" length="0.1"/></geometry><material name="iron"/></visual>
    <collision><origin xyz="0 0 0.022" rpy="0 1.5708 0"/><geometry><cylinder radius="0.011" length="0.1"/></geometry></collision>
    <collision><origin xyz="0.05 0 0.022"/><geometry><sphere radius="0.022"/></geometry></collision>
    <collision><origin xyz="-0.05 0 0.022"/><geometry><sphere radius="0.022"/></geometry></collision>
  </link>
</robot>
