<?xml version="1.0"?>
<!-- A brass padlock lying flat, modelled for graspsim: a 40 × 30 × 15 mm body and a steel
     shackle (three bars). 150 g, the centre of mass in the body. -->
<robot name="padlock">
  <material name="brass"><color rgba="0.78 0.62 0.25 1"/></material>
  <link name="padlock">
    <inertial><origin xyz="0 -0.006 0.0075"/><mass value="0.15"/>
      <inertia ixx="2.4e-5" iyy="2.2e-5" izz="4.1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 -0.015 0.0075"/><geometry><box size="0.04 0.03 0.015"/></geometry><material name="brass"/></visual>
    <collision><origin xyz="0 -0.015 0.0075"/><geometry><box size="0.04 0.03 0.015"/></geometry></collision>
    <collision><origin xyz="-0.013 0.012 0.0075"/><geometry><box size="0.006 0.024 0.006"/></geometry></collision>
    <collision><origin xyz="0.013 0.012 0.0075"/><geometry><box size="0.006 0.024 0.006"/></geometry></collision>
    <collision><origin xyz="0 0.027 0.0075"/><geometry><box size="0.032 0.006 0.006"/></geometry></collision>
  </link>
</robot>
