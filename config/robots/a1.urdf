<?xml version="1.0"?>
<!-- Our own description of the Unitree A1, written from its public dimensions and masses
     (trunk box 0.267 x 0.194 x 0.114 m; hips at (+-0.183, +-0.047, 0); thigh offset 0.085 m;
     thigh and calf 0.2 m; foot sphere 0.02 m; link masses hip 0.696, thigh 1.013, calf 0.166,
     foot 0.06 kg; total about 12.45 kg). Inertias are those of the collision primitives with
     each link's mass; efforts and speeds are Unitree's motor limits (33.5 N m, 21 rad/s).
     Joint order and names follow the Unitree SDK: FR, FL, RR, RL x hip, thigh, calf. -->
<robot name="a1">
  <link name="trunk">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="4.713"/>
      <inertia ixx="0.019886" ixy="0" ixz="0" iyy="0.033103" iyz="0" izz="0.042780"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.267 0.194 0.114"/></geometry></collision>
  </link>
  <joint name="imu_joint" type="fixed"><parent link="trunk"/><child link="imu_link"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>
  <link name="imu_link"/>
  <joint name="FR_hip_joint" type="revolute">
    <origin xyz="0.183 -0.047 0" rpy="0 0 0"/><parent link="trunk"/><child link="FR_hip"/>
    <axis xyz="1 0 0"/><limit lower="-0.803" upper="0.803" effort="33.5" velocity="21"/>
  </joint>
  <link name="FR_hip">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.696"/>
      <inertia ixx="0.000461" ixy="0" ixz="0" iyy="0.000736" iyz="0" izz="0.000461"/></inertial>
    <collision><origin xyz="0 0 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
  </link>
  <joint name="FR_thigh_joint" type="revolute">
    <origin xyz="0 -0.085 0" rpy="0 0 0"/><parent link="FR_hip"/><child link="FR_thigh"/>
    <axis xyz="0 1 0"/><limit lower="-1.047" upper="4.189" effort="33.5" velocity="21"/>
  </joint>
  <link name="FR_thigh">
    <inertial><origin xyz="0 0 -0.04" rpy="0 0 0"/><mass value="1.013"/>
      <inertia ixx="0.003428" ixy="0" ixz="0" iyy="0.003474" iyz="0" izz="0.000148"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.2"/></geometry></collision>
  </link>
  <joint name="FR_calf_joint" type="revolute">
    <origin xyz="0 0 -0.2" rpy="0 0 0"/><parent link="FR_thigh"/><child link="FR_calf"/>
    <axis xyz="0 1 0"/><limit lower="-2.697" upper="-0.916" effort="33.5" velocity="21"/>
  </joint>
  <link name="FR_calf">
    <inertial><origin xyz="0 0 -0.1" rpy="0 0 0"/><mass value="0.166"/>
      <inertia ixx="0.000557" ixy="0" ixz="0" iyy="0.000557" iyz="0" izz="0.0000071"/></inertial>
    <collision><origin xyz="0 0 -0.09" rpy="0 0 0"/><geometry><box size="0.016 0.016 0.18"/></geometry></collision>
  </link>
  <joint name="FR_foot_fixed" type="fixed"><origin xyz="0 0 -0.2" rpy="0 0 0"/><parent link="FR_calf"/><child link="FR_foot"/></joint>
  <link name="FR_foot">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.06"/>
      <inertia ixx="0.0000096" ixy="0" ixz="0" iyy="0.0000096" iyz="0" izz="0.0000096"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="FL_hip_joint" type="revolute">
    <origin xyz="0.183 0.047 0" rpy="0 0 0"/><parent link="trunk"/><child link="FL_hip"/>
    <axis xyz="1 0 0"/><limit lower="-0.803" upper="0.803" effort="33.5" velocity="21"/>
  </joint>
  <link name="FL_hip">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.696"/>
      <inertia ixx="0.000461" ixy="0" ixz="0" iyy="0.000736" iyz="0" izz="0.000461"/></inertial>
    <collision><origin xyz="0 0 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
  </link>
  <joint name="FL_thigh_joint" type="revolute">
    <origin xyz="0 0.085 0" rpy="0 0 0"/><parent link="FL_hip"/><child link="FL_thigh"/>
    <axis xyz="0 1 0"/><limit lower="-1.047" upper="4.189" effort="33.5" velocity="21"/>
  </joint>
  <link name="FL_thigh">
    <inertial><origin xyz="0 0 -0.04" rpy="0 0 0"/><mass value="1.013"/>
      <inertia ixx="0.003428" ixy="0" ixz="0" iyy="0.003474" iyz="0" izz="0.000148"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.2"/></geometry></collision>
  </link>
  <joint name="FL_calf_joint" type="revolute">
    <origin xyz="0 0 -0.2" rpy="0 0 0"/><parent link="FL_thigh"/><child link="FL_calf"/>
    <axis xyz="0 1 0"/><limit lower="-2.697" upper="-0.916" effort="33.5" velocity="21"/>
  </joint>
  <link name="FL_calf">
    <inertial><origin xyz="0 0 -0.1" rpy="0 0 0"/><mass value="0.166"/>
      <inertia ixx="0.000557" ixy="0" ixz="0" iyy="0.000557" iyz="0" izz="0.0000071"/></inertial>
    <collision><origin xyz="0 0 -0.09" rpy="0 0 0"/><geometry><box size="0.016 0.016 0.18"/></geometry></collision>
  </link>
  <joint name="FL_foot_fixed" type="fixed"><origin xyz="0 0 -0.2" rpy="0 0 0"/><parent link="FL_calf"/><child link="FL_foot"/></joint>
  <link name="FL_foot">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.06"/>
      <inertia ixx="0.0000096" ixy="0" ixz="0" iyy="0.0000096" iyz="0" izz="0.0000096"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="RR_hip_joint" type="revolute">
    <origin xyz="-0.183 -0.047 0" rpy="0 0 0"/><parent link="trunk"/><child link="RR_hip"/>
    <axis xyz="1 0 0"/><limit lower="-0.803" upper="0.803" effort="33.5" velocity="21"/>
  </joint>
  <link name="RR_hip">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.696"/>
      <inertia ixx="0.000461" ixy="0" ixz="0" iyy="0.000736" iyz="0" izz="0.000461"/></inertial>
    <collision><origin xyz="0 0 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
  </link>
  <joint name="RR_thigh_joint" type="revolute">
    <origin xyz="0 -0.085 0" rpy="0 0 0"/><parent link="RR_hip"/><child link="RR_thigh"/>
    <axis xyz="0 1 0"/><limit lower="-1.047" upper="4.189" effort="33.5" velocity="21"/>
  </joint>
  <link name="RR_thigh">
    <inertial><origin xyz="0 0 -0.04" rpy="0 0 0"/><mass value="1.013"/>
      <inertia ixx="0.003428" ixy="0" ixz="0" iyy="0.003474" iyz="0" izz="0.000148"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.2"/></geometry></collision>
  </link>
  <joint name="RR_calf_joint" type="revolute">
    <origin xyz="0 0 -0.2" rpy="0 0 0"/><parent link="RR_thigh"/><child link="RR_calf"/>
    <axis xyz="0 1 0"/><limit lower="-2.697" upper="-0.916" effort="33.5" velocity="21"/>
  </joint>
  <link name="RR_calf">
    <inertial><origin xyz="0 0 -0.1" rpy="0 0 0"/><mass value="0.166"/>
      <inertia ixx="0.000557" ixy="0" ixz="0" iyy="0.000557" iyz="0" izz="0.0000071"/></inertial>
    <collision><origin xyz="0 0 -0.09" rpy="0 0 0"/><geometry><box size="0.016 0.016 0.18"/></geometry></collision>
  </link>
  <joint name="RR_foot_fixed" type="fixed"><origin xyz="0 0 -0.2" rpy="0 0 0"/><parent link="RR_calf"/><child link="RR_foot"/></joint>
  <link name="RR_foot">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.06"/>
      <inertia ixx="0.0000096" ixy="0" ixz="0" iyy="0.0000096" iyz="0" izz="0.0000096"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="RL_hip_joint" type="revolute">
    <origin xyz="-0.183 0.047 0" rpy="0 0 0"/><parent link="trunk"/><child link="RL_hip"/>
    <axis xyz="1 0 0"/><limit lower="-0.803" upper="0.803" effort="33.5" velocity="21"/>
  </joint>
  <link name="RL_hip">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.696"/>
      <inertia ixx="0.000461" ixy="0" ixz="0" iyy="0.000736" iyz="0" izz="0.000461"/></inertial>
    <collision><origin xyz="0 0 0" rpy="1.5707963 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
  </link>
  <joint name="RL_thigh_joint" type="revolute">
    <origin xyz="0 0.085 0" rpy="0 0 0"/><parent link="RL_hip"/><child link="RL_thigh"/>
    <axis xyz="0 1 0"/><limit lower="-1.047" upper="4.189" effort="33.5" velocity="21"/>
  </joint>
  <link name="RL_thigh">
    <inertial><origin xyz="0 0 -0.04" rpy="0 0 0"/><mass value="1.013"/>
      <inertia ixx="0.003428" ixy="0" ixz="0" iyy="0.003474" iyz="0" izz="0.000148"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><box size="0.034 0.0245 0.2"/></geometry></collision>
  </link>
  <joint name="RL_calf_joint" type="revolute">
    <origin xyz="0 0 -0.2" rpy="0 0 0"/><parent link="RL_thigh"/><child link="RL_calf"/>
    <axis xyz="0 1 0"/><limit lower="-2.697" upper="-0.916" effort="33.5" velocity="21"/>
  </joint>
  <link name="RL_calf">
    <inertial><origin xyz="0 0 -0.1" rpy="0 0 0"/><mass value="0.166"/>
      <inertia ixx="0.000557" ixy="0" ixz="0" iyy="0.000557" iyz="0" izz="0.0000071"/></inertial>
    <collision><origin xyz="0 0 -0.09" rpy="0 0 0"/><geometry><box size="0.016 0.016 0.18"/></geometry></collision>
  </link>
  <joint name="RL_foot_fixed" type="fixed"><origin xyz="0 0 -0.2" rpy="0 0 0"/><parent link="RL_calf"/><child link="RL_foot"/></joint>
  <link name="RL_foot">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.06"/>
      <inertia ixx="0.0000096" ixy="0" ixz="0" iyy="0.0000096" iyz="0" izz="0.0000096"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
</robot>
