<?xml version="1.0"?>
<!-- A Robotiq 2F-85-style gripper, written for graspsim from the published outline (not Robotiq's
     file). The real hand closes its pads on a four-bar linkage; here each pad rides a prismatic
     joint with the same stroke: 85 mm open, pads 22 mm wide and 38 mm long. Base 130 × 70 mm,
     90 mm tall, on a coupling link above it; +z from the coupling towards the pads; q = 0 open,
     q = 0.0425 closed; force and speed come from the joints' effort and velocity. -->
<robot name="robotiq_2f85_style">
  <link name="robotiq_coupling">
    <collision><origin xyz="0 0 -0.007"/><geometry><cylinder radius="0.038" length="0.014"/></geometry></collision>
  </link>
  <joint name="robotiq_coupling_joint" type="fixed">
    <parent link="robotiq_coupling"/><child link="robotiq_85_base_link"/><origin xyz="0 0 0" rpy="0 0 1.5707963"/>
  </joint>
  <link name="robotiq_85_base_link">
    <inertial><origin xyz="0 0 0.045"/><mass value="0.9"/><inertia ixx="0.0011" iyy="0.0016" izz="0.0016" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.045"/><geometry><box size="0.13 0.07 0.09"/></geometry></collision>
  </link>
  <link name="left_inner_finger_pad">
    <inertial><origin xyz="-0.004 0 0.019"/><mass value="0.04"/><inertia ixx="6e-6" iyy="5e-6" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="-0.004 0 0.019"/><geometry><box size="0.008 0.022 0.038"/></geometry></collision>
  </link>
  <link name="right_inner_finger_pad">
    <inertial><origin xyz="0.004 0 0.019"/><mass value="0.04"/><inertia ixx="6e-6" iyy="5e-6" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.004 0 0.019"/><geometry><box size="0.008 0.022 0.038"/></geometry></collision>
  </link>
  <joint name="left_pad_joint" type="prismatic">
    <parent link="robotiq_85_base_link"/><child link="left_inner_finger_pad"/>
    <origin xyz="-0.0425 0 0.09"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.0425" effort="60" velocity="0.15"/>
  </joint>
  <joint name="right_pad_joint" type="prismatic">
    <parent link="robotiq_85_base_link"/><child link="right_inner_finger_pad"/>
    <origin xyz="0.0425 0 0.09"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.0425" effort="60" velocity="0.15"/>
    <mimic joint="left_pad_joint" multiplier="1" offset="0"/>
  </joint>
</robot>
