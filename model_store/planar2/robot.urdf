<?xml version="1.0"?>
<!-- planar2: the c2g-HOF paper's 2-link planar arm, seen from above (top view).
     Both joints rotate about the base z axis; links lie in the z = 0 plane. Link lengths 0.5 m + 0.5 m
     (reach 1.0 m). Collision capsules (a cylinder plus two end spheres, radius 0.03 m) cover the links.
     Joints are continuous; the planner uses the range [-pi, pi] (see planar2.json). -->
<robot name="planar2">
  <link name="base_link">
    <collision name="base">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="joint_1" type="continuous">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="10" velocity="2.0"/>
  </joint>
  <link name="link_1">
    <collision name="link_1_capsule_body">
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
    </collision>
    <collision name="link_1_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
    <collision name="link_1_capsule_end_b">
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="joint_2" type="continuous">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="10" velocity="2.0"/>
  </joint>
  <link name="link_2">
    <collision name="link_2_capsule_body">
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
    </collision>
    <collision name="link_2_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
    <collision name="link_2_capsule_end_b">
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link_2"/>
    <child link="tool_link"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool_link"/>
</robot>
