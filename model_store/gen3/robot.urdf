<?xml version="1.0"?>
<!-- gen3: Kinova Gen3 7-DoF, spherical wrist, no vision module, no gripper.
     Kinematics from Kinova's published joint table (all joint axes local +z; xyz in m, rpy in rad).
     Collision geometry: a cylinder for the base (0.055 m radius) and, for every moving link, a capsule
     (a cylinder plus two end spheres) from the link's joint origin to the next joint origin, radius
     0.055 m (shoulder, half arms), 0.05 m (forearm) and 0.045 m (wrist, bracelet), covering the
     actuators (about 9-10 cm across). The bracelet capsule reaches the end-effector flange.
     Continuous joints use the range [-pi, pi] in the planner (see gen3.json). -->
<robot name="gen3">
  <link name="base_link">
    <collision name="base_cylinder">
      <origin xyz="0 0 0.078215" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.15643"/></geometry>
    </collision>
  </link>
  <joint name="joint_1" type="continuous">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0.0 0.0 0.15643" rpy="3.14159265359 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit effort="39" velocity="1.3963"/>
  </joint>
  <link name="shoulder_link">
    <collision name="shoulder_capsule_body">
      <origin xyz="0.0 0.0026875 -0.06419" rpy="-3.099749199391 0.0 0.0"/>
      <geometry><cylinder radius="0.055" length="0.128492470694"/></geometry>
    </collision>
    <collision name="shoulder_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
    <collision name="shoulder_capsule_end_b">
      <origin xyz="0.0 0.005375 -0.12838" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="shoulder_link"/>
    <child link="half_arm_1_link"/>
    <origin xyz="0.0 0.005375 -0.12838" rpy="1.570796326795 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.24" upper="2.24" effort="39" velocity="1.3963"/>
  </joint>
  <link name="half_arm_1_link">
    <collision name="half_arm_1_capsule_body">
      <origin xyz="0.0 -0.10519 -0.0031875" rpy="1.601089367177 0.0 0.0"/>
      <geometry><cylinder radius="0.055" length="0.210476566451"/></geometry>
    </collision>
    <collision name="half_arm_1_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
    <collision name="half_arm_1_capsule_end_b">
      <origin xyz="0.0 -0.21038 -0.006375" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
  </link>
  <joint name="joint_3" type="continuous">
    <parent link="half_arm_1_link"/>
    <child link="half_arm_2_link"/>
    <origin xyz="0.0 -0.21038 -0.006375" rpy="-1.570796326795 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit effort="39" velocity="1.3963"/>
  </joint>
  <link name="half_arm_2_link">
    <collision name="half_arm_2_capsule_body">
      <origin xyz="0.0 0.0031875 -0.10519" rpy="-3.111299613208 0.0 0.0"/>
      <geometry><cylinder radius="0.055" length="0.210476566451"/></geometry>
    </collision>
    <collision name="half_arm_2_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
    <collision name="half_arm_2_capsule_end_b">
      <origin xyz="0.0 0.006375 -0.21038" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="half_arm_2_link"/>
    <child link="forearm_link"/>
    <origin xyz="0.0 0.006375 -0.21038" rpy="1.570796326795 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.57" upper="2.57" effort="39" velocity="1.3963"/>
  </joint>
  <link name="forearm_link">
    <collision name="forearm_capsule_body">
      <origin xyz="0.0 -0.104215 -0.0031875" rpy="1.60137260274 0.0 0.0"/>
      <geometry><cylinder radius="0.05" length="0.208527469473"/></geometry>
    </collision>
    <collision name="forearm_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
    <collision name="forearm_capsule_end_b">
      <origin xyz="0.0 -0.20843 -0.006375" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="joint_5" type="continuous">
    <parent link="forearm_link"/>
    <child link="spherical_wrist_1_link"/>
    <origin xyz="0.0 -0.20843 -0.006375" rpy="-1.570796326795 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit effort="39" velocity="1.2218"/>
  </joint>
  <link name="spherical_wrist_1_link">
    <collision name="spherical_wrist_1_capsule_body">
      <origin xyz="0.0 8.7525e-05 -0.052965" rpy="-3.139940148721 0.0 0.0"/>
      <geometry><cylinder radius="0.045" length="0.105930144636"/></geometry>
    </collision>
    <collision name="spherical_wrist_1_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
    <collision name="spherical_wrist_1_capsule_end_b">
      <origin xyz="0.0 0.00017505 -0.10593" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="spherical_wrist_1_link"/>
    <child link="spherical_wrist_2_link"/>
    <origin xyz="0.0 0.00017505 -0.10593" rpy="1.570796326795 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.09" upper="2.09" effort="39" velocity="1.2218"/>
  </joint>
  <link name="spherical_wrist_2_link">
    <collision name="spherical_wrist_2_capsule_body">
      <origin xyz="0.0 -0.052965 -8.7525e-05" rpy="1.572448831663 0.0 0.0"/>
      <geometry><cylinder radius="0.045" length="0.105930144636"/></geometry>
    </collision>
    <collision name="spherical_wrist_2_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
    <collision name="spherical_wrist_2_capsule_end_b">
      <origin xyz="0.0 -0.10593 -0.00017505" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <joint name="joint_7" type="continuous">
    <parent link="spherical_wrist_2_link"/>
    <child link="bracelet_link"/>
    <origin xyz="0.0 -0.10593 -0.00017505" rpy="-1.570796326795 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit effort="39" velocity="1.2218"/>
  </joint>
  <link name="bracelet_link">
    <collision name="bracelet_capsule_body">
      <origin xyz="0.0 0.0 -0.0307625" rpy="3.14159265359 0.0 3.14159265359"/>
      <geometry><cylinder radius="0.045" length="0.061525"/></geometry>
    </collision>
    <collision name="bracelet_capsule_end_a">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
    <collision name="bracelet_capsule_end_b">
      <origin xyz="0.0 0.0 -0.061525" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <joint name="end_effector" type="fixed">
    <parent link="bracelet_link"/>
    <child link="end_effector_link"/>
    <origin xyz="0 0 -0.061525" rpy="3.141592653589793 0 0"/>
  </joint>
  <link name="end_effector_link"/>
</robot>
