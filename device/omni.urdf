<?xml version="1.0"?>
<!--
  aclab simulated Phantom Omni: the three actuated joints (waist yaw, shoulder pitch, elbow pitch) and a
  fixed tip frame at the gimbal centre (the passive gimbal's axes meet there, so it does not change the
  translational Jacobian and is not modelled).

  SOURCED (public omni_description/urdf/omni.urdf of the ROS phantom_omni drivers; docs/decisions.md,
  device model): shoulder axis 0.125 m above the base, upper arm 0.134 m, forearm 0.1325 m from the
  elbow to the gimbal centre; joint ranges waist +-0.98 rad, shoulder 0...1.75 rad, elbow -0.81...1.25 rad
  (elbow relative to the upper arm).

  FRAME: the world (root link "device") is the OpenHaptics-like device frame: x right, y up, z toward the
  user, origin at the tip in the calibration pose q_cal = (0, 1.15, -0.30) rad.  q_cal was chosen by a grid
  search so that every point of the workspace box x +-90 mm, y -70...+5 mm, z +-30 mm (about the origin) is
  reached by the closed-form inverse kinematics with >= 0.2 rad to every joint limit while maximising the
  smallest singular value of J over the box (>= 0.07 m/rad; the planar singularities, elbow = +-pi/2, lie
  outside the elbow range).  Consequently the waist joint sits at (0, -0.0349 - 0.125, -0.1543) m here.

  JOINT CONVENTION: q0 waist yaw about +y (positive turns the arm toward +x); q1 shoulder pitch = elevation
  of the upper arm above the horizontal (0 = pointing toward the user, +z); q2 elbow relative to the upper
  arm (0 = forearm at a right angle, pointing down when q1 = 0; positive extends).
  PARALLELOGRAM: on the real Omni the elbow motor sits on the turret and drives the forearm through a
  parallelogram, so OpenHaptics' joint-3 angle is measured against ground: theta3 = q1 + q2.  aclab models
  the chain as serial (relative elbow q2) and lumps the parallelogram's links and the elbow rotor into the
  forearm inertia and the elbow armature (an approximation of the coupled inertia; documented assumption).

  ASSUMPTIONS (no public figures; marked "ASSUMED" below): link masses and inertias, rotor inertia
  (armature), viscous joint damping, Coulomb friction (set to 0: omitted), effort limits = motor peak
  0.44 N.m (3.3 N x 0.133 m).  Armature is not part of URDF; aclab reads it from the <aclab_armature> element
  below (pinocchio ignores it).  Values are tuned so that the apparent tip mass at q_cal is ~45 g (mean of the
  eigenvalues of (J M^-1 J^T)^-1, checked by tests/unit/test_omni.py).
  Gravity: the simulation runs with gravity OFF (ASSUMED: the stylus is carried by the hand and the real
  Omni's arm is counterbalanced / gravity-compensated), see device/omni.py.
-->
<robot name="phantom_omni_aclab">
  <!-- ASSUMED rotor inertia reflected to each joint (kg m^2): waist, shoulder, elbow -->
  <aclab_armature waist="4.0e-4" shoulder="4.0e-4" elbow="2.5e-4"/>

  <link name="device"/>

  <!-- turret: ASSUMED 80 g -->
  <link name="turret">
    <inertial>
      <origin xyz="0 0.0625 0" rpy="0 0 0"/>
      <mass value="0.080"/>
      <inertia ixx="1.2e-4" ixy="0" ixz="0" iyy="5.0e-5" iyz="0" izz="1.2e-4"/>
    </inertial>
  </link>
  <!-- upper arm: ASSUMED 35 g uniform rod of length 0.134 m along +z -->
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 0.067" rpy="0 0 0"/>
      <mass value="0.035"/>
      <inertia ixx="5.24e-5" ixy="0" ixz="0" iyy="5.24e-5" iyz="0" izz="1.0e-6"/>
    </inertial>
  </link>
  <!-- forearm (+ parallelogram links, lumped): ASSUMED 30 g uniform rod of 0.1325 m along -y -->
  <link name="forearm">
    <inertial>
      <origin xyz="0 -0.06625 0" rpy="0 0 0"/>
      <mass value="0.030"/>
      <inertia ixx="4.39e-5" ixy="0" ixz="0" iyy="1.0e-6" iyz="0" izz="4.39e-5"/>
    </inertial>
  </link>
  <link name="tip"/>

  <!-- waist yaw: SOURCED range; ASSUMED effort, velocity, damping -->
  <joint name="waist" type="revolute">
    <parent link="device"/>
    <child link="turret"/>
    <origin xyz="0 -0.15986260116514966 -0.15428197075956587" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.98" upper="0.98" effort="0.44" velocity="20"/>
    <dynamics damping="2.0e-4" friction="0"/>
  </joint>
  <!-- shoulder pitch: SOURCED 0.125 m above the base and range; ASSUMED effort, velocity, damping -->
  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0.125 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="1.75" effort="0.44" velocity="20"/>
    <dynamics damping="2.0e-4" friction="0"/>
  </joint>
  <!-- elbow pitch (relative): SOURCED upper arm 0.134 m and range; ASSUMED effort, velocity, damping -->
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 0.134" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.81" upper="1.25" effort="0.44" velocity="20"/>
    <dynamics damping="1.5e-4" friction="0"/>
  </joint>
  <!-- tip = gimbal centre: SOURCED forearm 0.1325 m -->
  <joint name="tip_joint" type="fixed">
    <parent link="forearm"/>
    <child link="tip"/>
    <origin xyz="0 -0.1325 0" rpy="0 0 0"/>
  </joint>
</robot>
