<!--
  Ball walker (Zheng & Yamane): a biped on a rolling cylinder, planar in the x-z plane.
  This file is the single source of the walker's physical parameters; the theory code reads
  them back from the compiled model (ballwalk_sim.theory.ball_walker.params).

  Coordinates: x forward, z up; a positive hinge angle about +y is the paper's clockwise-positive
  convention. compiler angle="radian": euler values are radians too.

  Layout (one body per leg, joints applied in order hip -> slide -> ankle):
    cylinder   slide x, slide z, hinge y; y-axis cylinder geom, r0 = 0.5, m0 = 157, I0 = 20
    torso      lump mass m2 = 61, I2 = 12 at the hips, planar joints (slide x, slide z, hinge y)
    foot_a/b   child of torso, body frame at the ankle, L0 = 0.8 below the hip at leg slide 0:
               hip_a (hinge at the hip), leg_a (slide along the leg, + = longer leg),
               ankle_a (hinge at the ankle, axis -y so that its angle is theta2 = b - alpha);
               foot mass m1 = 4, I1 = 0.05 at the ankle; box sole whose bottom face passes
               through the ankle, heel l_h = 0.10 m behind, toe l_t = 0.15 m ahead.
  Contact settings from the spec's measured MuJoCo lessons (rigid rolling to ~1e-4 rad/step).
-->
<mujoco model="ball_walker">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2e-4" integrator="implicitfast" cone="elliptic" iterations="100"
          tolerance="1e-10" gravity="0 0 -9.81"/>
  <default>
    <geom condim="3" friction="1 0.005 0.0001" solref="4e-4 1"
          solimp="0.9 0.9999 1e-5 0.5 2"/>
    <joint damping="0" armature="0"/>
  </default>
  <worldbody>
    <light pos="0 -4 4" dir="0 1 -1"/>
    <geom name="floor" type="plane" size="50 2 0.1" rgba="0.8 0.8 0.8 1"
          contype="1" conaffinity="1"/>
    <body name="cylinder" pos="0 0 0.5">
      <joint name="cyl_x" type="slide" axis="1 0 0"/>
      <joint name="cyl_z" type="slide" axis="0 0 1"/>
      <joint name="cyl_rot" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="157" diaginertia="20 20 20"/>
      <geom name="cylinder_geom" type="cylinder" size="0.5 0.3" euler="1.5708 0 0"
            rgba="0.3 0.5 0.8 1" contype="1" conaffinity="1"/>
      <geom name="cylinder_mark" type="box" size="0.02 0.31 0.4" contype="0" conaffinity="0"
            rgba="0.9 0.9 0.2 1"/>
    </body>
    <body name="torso" pos="0 0 1.8">
      <joint name="torso_x" type="slide" axis="1 0 0"/>
      <joint name="torso_z" type="slide" axis="0 0 1"/>
      <joint name="torso_pitch" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="61" diaginertia="12 12 12"/>
      <geom name="torso_geom" type="sphere" size="0.12" contype="0" conaffinity="0"
            rgba="0.8 0.3 0.3 1"/>
      <body name="foot_a" pos="0 0 -0.8">
        <joint name="hip_a" type="hinge" axis="0 1 0" pos="0 0 0.8"/>
        <joint name="leg_a" type="slide" axis="0 0 -1"/>
        <joint name="ankle_a" type="hinge" axis="0 -1 0" pos="0 0 0"/>
        <inertial pos="0 0 0" mass="4" diaginertia="0.05 0.05 0.05"/>
        <geom name="sole_a" type="box" size="0.125 0.05 0.005" pos="0.025 0.06 0.005"
              contype="2" conaffinity="1" rgba="0.2 0.7 0.3 1"/>
        <geom name="shank_a" type="capsule" fromto="0 0.06 0.01 0 0.06 0.75" size="0.015"
              contype="0" conaffinity="0" mass="0" rgba="0.3 0.3 0.3 1"/>
      </body>
      <body name="foot_b" pos="0 0 -0.8">
        <joint name="hip_b" type="hinge" axis="0 1 0" pos="0 0 0.8"/>
        <joint name="leg_b" type="slide" axis="0 0 -1"/>
        <joint name="ankle_b" type="hinge" axis="0 -1 0" pos="0 0 0"/>
        <inertial pos="0 0 0" mass="4" diaginertia="0.05 0.05 0.05"/>
        <geom name="sole_b" type="box" size="0.125 0.05 0.005" pos="0.025 -0.06 0.005"
              contype="2" conaffinity="1" rgba="0.2 0.3 0.7 1"/>
        <geom name="shank_b" type="capsule" fromto="0 -0.06 0.01 0 -0.06 0.75" size="0.015"
              contype="0" conaffinity="0" mass="0" rgba="0.3 0.3 0.3 1"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <!-- the lump mass rotates with the stance leg: the stance hip is locked (toggle at support
         exchange via data.eq_active); as stiff as the contacts (solref = 2 timestep): the
         default 0.02 s lets the lump mass wobble against the leg under the LQR torques -->
    <joint name="lock_hip_a" joint1="hip_a" polycoef="0 1 0 0 0" active="true"
           solref="4e-4 1"/>
    <joint name="lock_hip_b" joint1="hip_b" polycoef="0 1 0 0 0" active="false"
           solref="4e-4 1"/>
  </equality>
  <actuator>
    <!-- ctrlranges: over 2.5x the largest commands of the testbed's controllers on the shipped
         scenarios (contact swing: ankle 1976 N m, leg force 5710 N, hip 287 N m; kinematic
         swing: ankle 46 N m, leg force 654 N); tests/test_envs.py checks them -->
    <motor name="ankle_a_motor" joint="ankle_a" gear="1" ctrlrange="-5000 5000"/>
    <motor name="leg_a_force" joint="leg_a" gear="1" ctrlrange="-15000 15000"/>
    <motor name="ankle_b_motor" joint="ankle_b" gear="1" ctrlrange="-5000 5000"/>
    <motor name="leg_b_force" joint="leg_b" gear="1" ctrlrange="-15000 15000"/>
    <!-- swing-leg servo (contact swing mode): hip torques; the stance hip is locked -->
    <motor name="hip_a_motor" joint="hip_a" gear="1" ctrlrange="-1000 1000"/>
    <motor name="hip_b_motor" joint="hip_b" gear="1" ctrlrange="-1000 1000"/>
  </actuator>
</mujoco>
