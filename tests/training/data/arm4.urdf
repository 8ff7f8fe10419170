<?xml version="1.0"?>
<!-- arm4: a 4-DoF arm written for the bring-your-own-robot tests (none of the shipped robots): base yaw
     (revolute, about z), shoulder, elbow and wrist pitch (about y), links 0.35, 0.3 and 0.15 m on a 0.12 m
     column. Collision: capsules written as a cylinder plus a sphere at each end of its axis. -->
<robot name="arm4">
  <link name="base_link">
    <collision name="column">
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
    </collision>
  </link>
  <joint name="yaw" type="revolute">
    <parent link="base_link"/>
    <child link="turret_link"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="20" velocity="1.5"/>
  </joint>
  <link name="turret_link">
    <collision name="turret">
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret_link"/>
    <child link="upper_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" effort="20" velocity="1.5"/>
  </joint>
  <link name="upper_link">
    <collision name="upper_body"><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.035" length="0.35"/></geometry></collision>
    <collision name="upper_end_a"><origin xyz="0 0 0"/><geometry><sphere radius="0.035"/></geometry></collision>
    <collision name="upper_end_b"><origin xyz="0 0 0.35"/><geometry><sphere radius="0.035"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_link"/>
    <child link="fore_link"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="2.4" effort="10" velocity="1.5"/>
  </joint>
  <link name="fore_link">
    <collision name="fore_body"><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.03" length="0.3"/></geometry></collision>
    <collision name="fore_end_a"><origin xyz="0 0 0"/><geometry><sphere radius="0.03"/></geometry></collision>
    <collision name="fore_end_b"><origin xyz="0 0 0.3"/><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="wrist" type="revolute">
    <parent link="fore_link"/>
    <child link="hand_link"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="2.4" effort="5" velocity="2.0"/>
  </joint>
  <link name="hand_link">
    <collision name="hand_body"><origin xyz="0 0 0.075"/><geometry><cylinder radius="0.025" length="0.15"/></geometry></collision>
    <collision name="hand_end_a"><origin xyz="0 0 0"/><geometry><sphere radius="0.025"/></geometry></collision>
    <collision name="hand_end_b"><origin xyz="0 0 0.15"/><geometry><sphere radius="0.025"/></geometry></collision>
  </link>
</robot>
