<?xml version="1.0"?>
<!-- arm3: the c2g-HOF paper's 3-DoF arm standing on a table: base yaw (continuous, about z),
     base pitch (about y, 0 = upper arm vertical) and elbow pitch (about y). Base column 0.1 m tall,
     upper arm 0.4 m, forearm 0.35 m. Collision: a cylinder for the column, a sphere for the shoulder
     housing and capsules (cylinder + end spheres) for the two links. The table top is z = 0. -->
<robot name="arm3">
  <link name="base_link">
    <collision name="column">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="base_yaw" type="continuous">
    <parent link="base_link"/>
    <child link="turntable_link"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="2.0"/>
  </joint>
  <link name="turntable_link">
    <collision name="shoulder_housing">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
  </link>
  <joint name="base_pitch" type="revolute">
    <parent link="turntable_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="20" velocity="2.0"/>
  </joint>
  <link name="upper_arm_link">
    <collision name="upper_arm_capsule_body">
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.4"/></geometry>
    </collision>
    <collision name="upper_arm_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
    <collision name="upper_arm_capsule_end_b">
      <origin xyz="0 0 0.4" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <joint name="elbow_pitch" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="10" velocity="2.0"/>
  </joint>
  <link name="forearm_link">
    <collision name="forearm_capsule_body">
      <origin xyz="0 0 0.175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.35"/></geometry>
    </collision>
    <collision name="forearm_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
    <collision name="forearm_capsule_end_b">
      <origin xyz="0 0 0.35" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
    </collision>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="forearm_link"/>
    <child link="tool_link"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
  </joint>
  <link name="tool_link"/>
</robot>
