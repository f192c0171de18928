<?xml version="1.0"?>
<!-- The controller's view of the paper's Sec. IV arm: one rigid prismatic joint along the
     world x axis carrying the manipulator and end-effector masses, m1 + m2 = 120 kg
     (the k1/b1 flexibility between them is invisible to the controller). The end-effector
     frame "ee" is 0.1 m ahead of the joint coordinate (the paper's free length of k1, so that
     under the controller's rigid view ee = x2 = x1 + 0.1 m); the k2 spring (the object/RCC/
     force-sensor flexibility) attaches there. -->
<robot name="prismatic_1dof">
  <link name="base"/>
  <link name="carriage">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="120.0"/>
      <inertia ixx="1.0" ixy="0" ixz="0" iyy="1.0" iyz="0" izz="1.0"/>
    </inertial>
  </link>
  <link name="ee"/>
  <joint name="joint_1" type="prismatic">
    <parent link="base"/>
    <child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-10.0" upper="10.0" effort="5000.0" velocity="10.0"/>
  </joint>
  <joint name="ee_fixed" type="fixed">
    <parent link="carriage"/>
    <child link="ee"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
