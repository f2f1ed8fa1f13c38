<?xml version="1.0"?>
<!-- A toy T-block: two boxes, each with its own origin. -->
<robot name="tee">
  <material name="wood"><color rgba="0.72 0.55 0.3 1"/></material>
  <link name="tee">
    <inertial><origin xyz="0 0.016 0.015"/><mass value="0.12"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.015"/><geometry><box size="0.09 0.025 0.03"/></geometry><material name="wood"/></visual>
    <collision><origin xyz="0 0 0.015"/><geometry><box size="0.09 0.025 0.03"/></geometry></collision>
    <collision><origin xyz="0 0.04 0.015"/><geometry><box size="0.025 0.06 0.03"/></geometry></collision>
  </link>
</robot>
