<?xml version="1.0"?>
<!-- The mug mesh, scaled down 10 %, through a package:// URI (package "objects" = scenes/objects). -->
<robot name="mug">
  <material name="glaze"><color rgba="0.2 0.45 0.7 1"/></material>
  <link name="mug">
    <inertial><origin xyz="0.003 0 0.032"/><mass value="0.25"/><inertia ixx="3e-4" iyy="3e-4" izz="2e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="package://objects/mug.obj" scale="0.9 0.9 0.9"/></geometry><material name="glaze"/></visual>
    <collision><geometry><mesh filename="package://objects/mug.obj" scale="0.9 0.9 0.9"/></geometry></collision>
  </link>
</robot>
