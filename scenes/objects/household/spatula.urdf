<?xml version="1.0"?>
<!-- A kitchen spatula, modelled for graspsim: a 14 cm handle and a 9 × 7 cm blade 2 mm thick.
     60 g, the centre of mass towards the handle's end. -->
<robot name="spatula">
  <material name="nylon"><color rgba="0.15 0.15 0.17 1"/></material>
  <link name="spatula">
    <inertial><origin xyz="-0.02 0 0.006"/><mass value="0.06"/>
      <inertia ixx="3e-5" iyy="1.9e-4" izz="2.2e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="-0.05 0 0.008"/><geometry><box size="0.14 0.022 0.016"/></geometry><material name="nylon"/></visual>
    <collision><origin xyz="-0.05 0 0.008"/><geometry><box size="0.14 0.022 0.016"/></geometry></collision>
    <collision><origin xyz="0.065 0 0.001"/><geometry><box size="0.09 0.07 0.002"/></geometry></collision>
  </link>
</robot>
