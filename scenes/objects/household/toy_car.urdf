<?xml version="1.0"?>
<!-- A die-cast toy car, modelled for graspsim: a body on four wheels. 80 g, heavy in its base. -->
<robot name="toy_car">
  <material name="paint"><color rgba="0.1 0.35 0.8 1"/></material>
  <link name="toy_car">
    <inertial><origin xyz="0 0 0.014"/><mass value="0.08"/>
      <inertia ixx="1.5e-5" iyy="4.0e-5" izz="4.6e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.019"/><geometry><box size="0.075 0.032 0.022"/></geometry><material name="paint"/></visual>
    <collision><origin xyz="0 0 0.019"/><geometry><box size="0.075 0.032 0.022"/></geometry></collision>
    <collision><origin xyz="0.024 0.016 0.008" rpy="1.5708 0 0"/><geometry><cylinder radius="0.008" length="0.006"/></geometry></collision>
    <collision><origin xyz="-0.024 0.016 0.008" rpy="1.5708 0 0"/><geometry><cylinder radius="0.008" length="0.006"/></geometry></collision>
    <collision><origin xyz="0.024 -0.016 0.008" rpy="1.5708 0 0"/><geometry><cylinder radius="0.008" length="0.006"/></geometry></collision>
    <collision><origin xyz="-0.024 -0.016 0.008" rpy="1.5708 0 0"/><geometry><cylinder radius="0.008" length="0.006"/></geometry></collision>
  </link>
</robot>
