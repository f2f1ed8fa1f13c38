<?xml version="1.0"?>
<!-- graspsim's parallel-jaw gripper: 80 mm maximum opening, finger pads 2 cm wide (y),
     1 cm thick (x), 5 cm long (z); palm 0.5 kg, fingers 50 g. The palm frame's origin is the palm's
     centre; the fingers hang below it and close along x. -->
<robot name="parallel_jaw">
  <material name="steel"><color rgba="0.6 0.62 0.65 1"/></material>
  <link name="palm">
    <inertial><mass value="0.5"/><inertia ixx="6e-4" iyy="1e-4" izz="6e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="0.12 0.04 0.03"/></geometry><material name="steel"/></visual>
    <collision><geometry><box size="0.12 0.04 0.03"/></geometry></collision>
  </link>
  <link name="left_finger">
    <inertial><origin xyz="0 0 -0.025"/><mass value="0.05"/><inertia ixx="1.2e-5" iyy="1.1e-5" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 -0.025"/><geometry><box size="0.01 0.02 0.05"/></geometry><material name="steel"/></visual>
    <collision><origin xyz="0 0 -0.025"/><geometry><box size="0.01 0.02 0.05"/></geometry></collision>
  </link>
  <link name="right_finger">
    <inertial><origin xyz="0 0 -0.025"/><mass value="0.05"/><inertia ixx="1.2e-5" iyy="1.1e-5" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 -0.025"/><geometry><box size="0.01 0.02 0.05"/></geometry><material name="steel"/></visual>
    <collision><origin xyz="0 0 -0.025"/><geometry><box size="0.01 0.02 0.05"/></geometry></collision>
  </link>
  <!-- q = 0: open, inner faces at x = ±0.04; q = 0.04: closed. -->
  <joint name="left_finger_joint" type="prismatic">
    <parent link="palm"/><child link="left_finger"/>
    <origin xyz="-0.045 0 -0.015"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04" effort="40" velocity="0.1"/>
  </joint>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="palm"/><child link="right_finger"/>
    <origin xyz="0.045 0 -0.015"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.04" effort="40" velocity="0.1"/>
    <mimic joint="left_finger_joint" multiplier="1" offset="0"/>
  </joint>
</robot>
