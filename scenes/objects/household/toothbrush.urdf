<?xml version="1.0"?>
<!-- A toothbrush lying on its back, modelled for graspsim: a 19 cm handle and a bristle head.
     18 g. -->
<robot name="toothbrush">
  <material name="plastic"><color rgba="0.2 0.75 0.7 1"/></material>
  <link name="toothbrush">
    <inertial><origin xyz="-0.01 0 0.007"/><mass value="0.018"/>
      <inertia ixx="4e-7" iyy="5.5e-5" izz="5.5e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.006"/><geometry><box size="0.19 0.013 0.012"/></geometry><material name="plastic"/></visual>
    <collision><origin xyz="0 0 0.006"/><geometry><box size="0.19 0.013 0.012"/></geometry></collision>
    <collision><origin xyz="0.08 0 0.016"/><geometry><box size="0.025 0.012 0.01"/></geometry></collision>
  </link>
</robot>
