<?xml version="1.0"?>
<!-- The paper's two-link arm (section 4: m1 = 1 kg, m2 = 0.25 kg,
     l1 = l2 = 0.2 m, point masses at the link tips, torque limits 10 and
     1 N m) written as a URDF. It moves in the x-z plane: the joints turn
     about -y, so that the base frame's (x, z) is the paper's (x, y), with
     gravity along -z. The cylinders, the sphere and the box are for
     drawings only (the replay of report.html): they carry no mass.
     Written for this project (MIT OR Apache-2.0, as the project). -->
<robot name="paper-two-link">
  <link name="base">
    <visual>
      <origin xyz="0 0 -0.03"/>
      <geometry><box size="0.06 0.06 0.02"/></geometry>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.2"/></geometry>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.008" length="0.2"/></geometry>
    </visual>
  </link>
  <link name="tip">
    <visual>
      <geometry><sphere radius="0.012"/></geometry>
    </visual>
  </link>
  <joint name="shoulder" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 -1 0"/>
    <limit effort="10" velocity="10"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.2 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1" velocity="10"/>
  </joint>
  <joint name="tool" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.2 0 0"/>
  </joint>
</robot>
