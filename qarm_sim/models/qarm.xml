<!--
  Quanser QArm digital twin, MJCF for MuJoCo 4.x.

  Frames: every body frame is parallel to the world frame at home (all joints 0),
  so positions below are offsets in the home pose. Numbers and their sources
  (keys as in qarm_sim/specs.py and the README):
    - Lengths L1..L5 = 0.14, 0.35, 0.05, 0.25, 0.15 m (FK, HAL). Home puts the tool
      site at (0.45, 0, 0.49) m: shoulder at z = L1, elbow at (L3, 0, L1 + L2),
      tool at (L3 + L4 + L5, 0, L1 + L2).
    - Joint ranges (UM): base +-170 deg, shoulder +-85, elbow -95..+75, wrist +-160.
    - Masses, COM distances lambda_c and axial/lateral inertias (DP table 1); COMs
      placed with the DH conventions 1r_c1 = [0, lc1, 0], 2r_c2 = [-lc2, 0, 0],
      3r_c3 = [0, 0, lc3], 4r_c4 = [0, 0, -lc4]. Link 4 axial inertia 6.528e-4 is
      the DP table's (DYN's code has 5.528e-4). Link 1 has no lateral inertia in the
      table; it only turns about z, so its lateral value does not enter the dynamics.
    - armature = reflected rotor inertia J * GR^2 (DYN): base 0.28, shoulder 0.56,
      elbow 0.14 kg m^2. The wrist is not in DYN: 0.02 kg m^2 (inferred, XM430
      rotor scaled from the XM540 figures by stall torque).
    - damping = viscous Bv, frictionloss = Coulomb Bc (DYN):
      Bv = [0.2119, 0.0457, 0.001, 0.008], Bc = [0.0838, 0.6701, 0.6156, 0.0275].
    - The motors are not actuators here: qarm_sim/motor.py turns duty cycles into
      joint torques (DC-motor model of the Dynamixels) applied through ctrl of
      plain torque motors with gear 1.
    - The gripper (XC430) is modelled only as the tool site and an optional payload
      body whose mass is 0 unless a scenario sets it.
  Joint limits are hard stops (stiff limit constraints). Links do not collide (contacts are disabled).
-->
<mujoco model="qarm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" limited="true" solreflimit="0.002 1" solimplimit="0.95 0.99 0.001"/>
    <geom contype="0" conaffinity="0" rgba="0.15 0.15 0.15 1"/>
    <motor gear="1" ctrllimited="false"/>
  </default>
  <worldbody>
    <light pos="0.3 -1 1.5" dir="-0.2 1 -1"/>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.8 0.8 0.8 1"/>
    <geom name="base_plate" type="cylinder" size="0.08 0.01" pos="0 0 0.01"/>
    <body name="link1" pos="0 0 0">
      <joint name="base_joint" axis="0 0 1" range="-2.96706 2.96706"
             armature="0.28" damping="0.2119" frictionloss="0.0838"/>
      <inertial pos="0 0 0.1001" mass="0.7906" diaginertia="1.489e-3 1.489e-3 1.489e-3"/>
      <geom type="cylinder" size="0.05 0.06" pos="0 0 0.08" rgba="0.2 0.2 0.25 1"/>
      <body name="link2" pos="0 0 0.14">
        <joint name="shoulder_joint" axis="0 1 0" range="-1.48353 1.48353"
               armature="0.56" damping="0.0457" frictionloss="0.6701"/>
        <inertial pos="0.034854 0 0.243976" zaxis="0.141421 0 0.989949" mass="0.4591"
                  diaginertia="9.610e-3 9.610e-3 1.922e-4"/>
        <geom type="capsule" fromto="0 0 0 0.05 0 0.35" size="0.025" rgba="0.85 0.45 0.1 1"/>
        <body name="link3" pos="0.05 0 0.35">
          <joint name="arm_joint" axis="0 1 0" range="-1.65806 1.30900"
                 armature="0.14" damping="0.001" frictionloss="0.6156"/>
          <inertial pos="0.1561 0 0" zaxis="1 0 0" mass="0.269"
                    diaginertia="2.069e-3 2.069e-3 2.679e-4"/>
          <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.022" rgba="0.85 0.45 0.1 1"/>
          <body name="link4" pos="0.25 0 0">
            <joint name="wrist_joint" axis="1 0 0" range="-2.79253 2.79253"
                   armature="0.02" damping="0.008" frictionloss="0.0275"/>
            <inertial pos="0.0502 0 0" zaxis="1 0 0" mass="0.257"
                      diaginertia="1.120e-3 1.120e-3 6.528e-4"/>
            <geom type="box" size="0.06 0.03 0.03" pos="0.07 0 0" rgba="0.3 0.3 0.3 1"/>
            <site name="tool" pos="0.15 0 0" size="0.01"/>
            <body name="payload" pos="0.15 0 0">
              <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="base_motor" joint="base_joint"/>
    <motor name="shoulder_motor" joint="shoulder_joint"/>
    <motor name="arm_motor" joint="arm_joint"/>
    <motor name="wrist_motor" joint="wrist_joint"/>
  </actuator>
</mujoco>
