<?xml version="1.0"?>
<!-- graspsim's pivoting-jaw gripper (PR2-style, many low-cost hands): two jaws on hinges 12 cm
     apart, each turning about its own axis (y), the right one mimicking the left. A jaw is an arm
     9 cm long with a rubber pad on its tip's inner side, so the pads close along an arc: from about
     76 mm apart at q = 0.1 rad to about 7 mm at 0.6, rising 1.5 cm as they do. Effort 2.5 N·m at the
     hinge, about 30 N at the pad. The palm frame's origin is the palm's centre. -->
<robot name="pivot_jaw">
  <material name="steel"><color rgba="0.6 0.62 0.65 1"/></material>
  <material name="rubber"><color rgba="0.15 0.15 0.15 1"/></material>
  <link name="palm">
    <inertial><mass value="0.5"/><inertia ixx="7e-5" iyy="8.5e-4" izz="8.8e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="0.14 0.04 0.03"/></geometry><material name="steel"/></visual>
    <collision><geometry><box size="0.14 0.04 0.03"/></geometry></collision>
  </link>
  <link name="left_jaw">
    <inertial><origin xyz="0.002 0 -0.05"/><mass value="0.04"/><inertia ixx="3e-5" iyy="3e-5" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 -0.045"/><geometry><box size="0.008 0.02 0.09"/></geometry><material name="steel"/></visual>
    <visual><origin xyz="0.009 0 -0.08"/><geometry><box size="0.01 0.025 0.02"/></geometry><material name="rubber"/></visual>
    <collision><origin xyz="0 0 -0.045"/><geometry><box size="0.008 0.02 0.09"/></geometry></collision>
    <collision><origin xyz="0.009 0 -0.08"/><geometry><box size="0.01 0.025 0.02"/></geometry></collision>
  </link>
  <link name="right_jaw">
    <inertial><origin xyz="-0.002 0 -0.05"/><mass value="0.04"/><inertia ixx="3e-5" iyy="3e-5" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 -0.045"/><geometry><box size="0.008 0.02 0.09"/></geometry><material name="steel"/></visual>
    <visual><origin xyz="-0.009 0 -0.08"/><geometry><box size="0.01 0.025 0.02"/></geometry><material name="rubber"/></visual>
    <collision><origin xyz="0 0 -0.045"/><geometry><box size="0.008 0.02 0.09"/></geometry></collision>
    <collision><origin xyz="-0.009 0 -0.08"/><geometry><box size="0.01 0.025 0.02"/></geometry></collision>
  </link>
  <!-- Positive q turns each jaw's tip inwards: about -y on the left, +y on the right. -->
  <joint name="left_jaw_joint" type="revolute">
    <parent link="palm"/><child link="left_jaw"/>
    <origin xyz="-0.06 0 -0.015"/><axis xyz="0 -1 0"/>
    <limit lower="0.1" upper="0.6" effort="2.5" velocity="1.0"/>
  </joint>
  <joint name="right_jaw_joint" type="revolute">
    <parent link="palm"/><child link="right_jaw"/>
    <origin xyz="0.06 0 -0.015"/><axis xyz="0 1 0"/>
    <limit lower="0.1" upper="0.6" effort="2.5" velocity="1.0"/>
    <mimic joint="left_jaw_joint" multiplier="1" offset="0"/>
  </joint>
</robot>
