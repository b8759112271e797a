<mujoco model="irb6620">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option gravity="0.0 0.0 -9.81"/>
  <default>
    <default class="irb6620">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" mass="0"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="base_link">
      <geom class="visual" type="cylinder" fromto="0.0 0.0 0.0 0.0 0.0 0.1" size="0.2657982045357853" rgba="0.25 0.25 0.27 1"/>
      <body name="link_1" pos="0.0 0.0 0.0">
        <joint name="joint_1" type="hinge" axis="0.0 0.0 1.0" range="-2.9670597283903604 2.9670597283903604" armature="0.0" damping="0.0" frictionloss="0.0"/>
        <inertial pos="0.148912 0.0326312 0.52935" mass="234.08724880630683" fullinertia="10.09164421666291 16.33850129052189 12.9481943526694 -0.8015188939918654 -4.67443443964604 -0.9638588142194602"/>
        <geom class="visual" type="cylinder" fromto="0.0 0.0 -0.09967432670091947 0.0 0.0 0.09967432670091947" size="0.18273626561835238" rgba="0.25 0.25 0.27 1"/>
        <geom class="visual" type="capsule" fromto="0.0 0.0 0.0 0.0 0.0 0.68" size="0.1661238778348658" rgba="0.93 0.45 0.1 1"/>
        <geom class="visual" type="capsule" fromto="0.0 0.0 0.68 0.32 0.0 0.68" size="0.1661238778348658" rgba="0.93 0.45 0.1 1"/>
        <body name="link_2" pos="0.32 0.0 0.68">
          <joint name="joint_2" type="hinge" axis="0.0 1.0 0.0" range="-1.1344640137963142 2.443460952792061" armature="0.0" damping="0.0" frictionloss="0.0"/>
          <inertial pos="0.00020176599999999212 -0.2183342 0.41803200000000007" mass="117.52655070160134" fullinertia="11.354701890539303 11.614368348631038 0.9880142581834149 0.0002599308351352709 -0.00198495306739448 1.0807068945524292"/>
          <geom class="visual" type="cylinder" fromto="0.0 -0.07152537100752523 0.0 0.0 0.07152537100752523 0.0" size="0.1311298468471296" rgba="0.25 0.25 0.27 1"/>
          <geom class="visual" type="capsule" fromto="0.0 0.0 0.0 0.0 0.0 0.975" size="0.11920895167920874" rgba="0.93 0.45 0.1 1"/>
          <body name="link_3" pos="0.0 0.0 0.975">
            <joint name="joint_3" type="hinge" axis="0.0 1.0 0.0" range="-3.141592653589793 1.2217304763960306" armature="0.0" damping="0.0" frictionloss="0.0"/>
            <inertial pos="-0.048133499999999996 0.007824999999999999 0.11764299999999994" mass="142.5463323203208" fullinertia="4.2623860198587895 3.9310018112829925 4.240658900949412 0.5272386661731846 0.5755166895514833 -0.7415520458019839"/>
            <geom class="visual" type="cylinder" fromto="0.0 -0.15 0.0 0.0 0.15 0.0" size="0.275" rgba="0.25 0.25 0.27 1"/>
            <geom class="visual" type="capsule" fromto="0.0 0.0 0.0 0.0 0.0 0.2" size="0.25" rgba="0.93 0.45 0.1 1"/>
            <body name="link_4" pos="0.0 0.0 0.2">
              <joint name="joint_4" type="hinge" axis="1.0 0.0 0.0" range="-5.235987755982989 5.235987755982989" armature="0.0" damping="0.0" frictionloss="0.0"/>
              <inertial pos="0.573175 -0.0139217 1.0913899999964727e-05" mass="103.00918365351384" fullinertia="1.429848914767941 4.14513261008062 4.8990453781528975 0.23201203507921456 -0.00021890200107779496 9.288069462512058e-05"/>
              <geom class="visual" type="cylinder" fromto="-0.07020541238781688 0.0 0.0 0.07020541238781688 0.0 0.0" size="0.12870992271099763" rgba="0.25 0.25 0.27 1"/>
              <geom class="visual" type="capsule" fromto="0.0 0.0 0.0 0.887 0.0 0.0" size="0.11700902064636147" rgba="0.93 0.45 0.1 1"/>
              <body name="link_5" pos="0.887 0.0 0.0">
                <joint name="joint_5" type="hinge" axis="0.0 1.0 0.0" range="-2.2689280275926285 2.2689280275926285" armature="0.0" damping="0.0" frictionloss="0.0"/>
                <inertial pos="0.03630419999999979 0.002129999999999993 4.463480007821374e-08" mass="17.750070212472966" fullinertia="0.07010921336144375 0.12899116625250573 0.13925220896432933 0.0034807428751482254 2.247975361163142e-08 -6.37126765221906e-08"/>
                <geom class="visual" type="cylinder" fromto="0.0 -0.06137329945552633 0.0 0.0 0.06137329945552633 0.0" size="0.11251771566846495" rgba="0.25 0.25 0.27 1"/>
                <geom class="visual" type="capsule" fromto="0.0 0.0 0.0 0.2 0.0 0.0" size="0.10228883242587722" rgba="0.93 0.45 0.1 1"/>
                <body name="link_6" pos="0.2 0.0 0.0">
                  <joint name="joint_6" type="hinge" axis="1.0 0.0 0.0" range="-5.235987755982989 5.235987755982989" armature="0.0" damping="0.0" frictionloss="0.0"/>
                  <inertial pos="-0.018059000000000047 5.76129e-17 9.490460000094458e-06" mass="2.579867144449596" fullinertia="0.012423785689379373 0.006474571886495745 0.006472636529685331 -8.343104112702197e-19 1.2633863193724998e-06 -1.7717570824524485e-22"/>
                  <geom class="visual" type="cylinder" fromto="-0.05231944243838524 0.0 0.0 0.05231944243838524 0.0 0.0" size="0.09591897780370628" rgba="0.25 0.25 0.27 1"/>
                  <site name="tool0" pos="0.0 0.0 0.0" quat="0.7071067811865476 0.0 0.7071067811865475 0.0" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="joint_1" joint="joint_1" gear="1" ctrlrange="-4400.0 4400.0"/>
    <motor name="joint_2" joint="joint_2" gear="1" ctrlrange="-15230.0 15230.0"/>
    <motor name="joint_3" joint="joint_3" gear="1" ctrlrange="-2770.0 2770.0"/>
    <motor name="joint_4" joint="joint_4" gear="1" ctrlrange="-736.0 736.0"/>
    <motor name="joint_5" joint="joint_5" gear="1" ctrlrange="-736.0 736.0"/>
    <motor name="joint_6" joint="joint_6" gear="1" ctrlrange="-383.0 383.0"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0.0 0.0 0.0 0.0 0.0 0.0" ctrl="0.0 0.0 0.0 0.0 0.0 0.0"/>
  </keyframe>
</mujoco>
