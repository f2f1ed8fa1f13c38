<?xml version="1.0"?>
<!-- A Franka Panda-style hand, written for graspsim from the published outline (not Franka's
     file), in the conventions of the manufacturer's description: the arm's last links above the
     hand; hand link `panda_hand`, its +z from the flange towards the fingertips; finger joints
     `panda_finger_joint1` / `panda_finger_joint2` (the second mimics the first) moving along
     +y / -y, q = 0 closed and q = 0.04 open (80 mm); collision geometry as OBJ meshes found through
     package://; the grasp target 0.105 m along +z. -->
<robot name="panda_hand_style">
  <link name="panda_link6">
    <collision><origin xyz="0 0 -0.05"/><geometry><cylinder radius="0.055" length="0.1"/></geometry></collision>
  </link>
  <link name="panda_link7">
    <inertial><mass value="0.73"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision>
  </link>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/><child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="panda_link8"/>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/><child link="panda_link8"/><origin xyz="0 0 0.107"/>
  </joint>
  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/><child link="panda_hand"/><origin xyz="0 0 0" rpy="0 0 -0.7853982"/>
  </joint>
  <link name="panda_hand">
    <inertial><origin xyz="0 0 0.03"/><mass value="0.73"/><inertia ixx="0.0025" iyy="0.0004" izz="0.0025" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="package://franka_description/meshes/collision/hand.obj"/></geometry></visual>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/hand.obj"/></geometry></collision>
  </link>
  <link name="panda_leftfinger">
    <inertial><origin xyz="0 0.006 0.027"/><mass value="0.015"/><inertia ixx="2.4e-6" iyy="2.4e-6" izz="7e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="package://franka_description/meshes/collision/finger.obj"/></geometry></collision>
  </link>
  <link name="panda_rightfinger">
    <inertial><origin xyz="0 -0.006 0.027"/><mass value="0.015"/><inertia ixx="2.4e-6" iyy="2.4e-6" izz="7e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 3.14159265"/><geometry><mesh filename="package://franka_description/meshes/collision/finger.obj"/></geometry></collision>
  </link>
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/><child link="panda_leftfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/><child link="panda_rightfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" effort="20" velocity="0.2"/>
    <mimic joint="panda_finger_joint1"/>
  </joint>
</robot>
