<?xml version="1.0"?>
<robot name="irb6620">
  <link name="base_link"/>
  <link name="link_1">
    <inertial>
      <origin xyz="0.148912 0.0326312 0.52935" rpy="0 0 0"/>
      <mass value="234.08724880630683"/>
      <inertia ixx="10.09164421666291" ixy="-0.8015188939918654" ixz="-4.67443443964604" iyy="16.33850129052189" iyz="-0.9638588142194602" izz="12.9481943526694"/>
    </inertial>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="4400.0" velocity="1.7453292519943295"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0.00020176599999999212 -0.2183342 0.41803200000000007" rpy="0 0 0"/>
      <mass value="117.52655070160134"/>
      <inertia ixx="11.354701890539303" ixy="0.0002599308351352709" ixz="-0.00198495306739448" iyy="11.614368348631038" iyz="1.0807068945524292" izz="0.9880142581834149"/>
    </inertial>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.32 0.0 0.68" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.1344640137963142" upper="2.443460952792061" effort="15230.0" velocity="1.5707963267948966"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="-0.048133499999999996 0.007824999999999999 0.11764299999999994" rpy="0 0 0"/>
      <mass value="142.5463323203208"/>
      <inertia ixx="4.2623860198587895" ixy="0.5272386661731846" ixz="0.5755166895514833" iyy="3.9310018112829925" iyz="-0.7415520458019839" izz="4.240658900949412"/>
    </inertial>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.0 0.0 0.975" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="1.2217304763960306" effort="2770.0" velocity="1.5707963267948966"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0.573175 -0.0139217 1.0913899999964727e-05" rpy="0 0 0"/>
      <mass value="103.00918365351384"/>
      <inertia ixx="1.429848914767941" ixy="0.23201203507921456" ixz="-0.00021890200107779496" iyy="4.14513261008062" iyz="9.288069462512058e-05" izz="4.8990453781528975"/>
    </inertial>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.0 0.0 0.2" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-5.235987755982989" upper="5.235987755982989" effort="736.0" velocity="2.6179938779914944"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0.03630419999999979 0.002129999999999993 4.463480007821374e-08" rpy="0 0 0"/>
      <mass value="17.750070212472966"/>
      <inertia ixx="0.07010921336144375" ixy="0.0034807428751482254" ixz="2.247975361163142e-08" iyy="0.12899116625250573" iyz="-6.37126765221906e-08" izz="0.13925220896432933"/>
    </inertial>
  </link>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.887 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-2.2689280275926285" upper="2.2689280275926285" effort="736.0" velocity="2.0943951023931953"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="-0.018059000000000047 5.76129e-17 9.490460000094458e-06" rpy="0 0 0"/>
      <mass value="2.579867144449596"/>
      <inertia ixx="0.012423785689379373" ixy="-8.343104112702197e-19" ixz="1.2633863193724998e-06" iyy="0.006474571886495745" iyz="-1.7717570824524485e-22" izz="0.006472636529685331"/>
    </inertial>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.2 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-5.235987755982989" upper="5.235987755982989" effort="383.0" velocity="3.3161255787892263"/>
  </joint>
  <link name="tool0"/>
  <joint name="tool0_joint" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/>
  </joint>
</robot>
