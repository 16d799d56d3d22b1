<!--
  Asano's underactuated planar biped with semicircular feet (seed 002, section V).

  Parameters (shared/spec/asano.md; the paper says only "same as in [3]"): leg point mass
  m = 5 kg at a = 0.5 m above the foot end (b = 0.5 m below the hip), hip point mass mH = 10 kg,
  leg length l = a + b = 1 m, foot arc radius r = 0.2 m with its centre on the leg axis at
  l - r from the hip, alpha = 0.2 rad (custom numeric "alpha": impact at theta1 = -theta2 = alpha).
  Named parameters (ballwalk_sim.walkers.semicircular_biped.PARAMETERS): leg_mass, hip_mass, a, b,
  foot_radius, alpha, slope, leg_inertia, friction, timestep, solref_timeconst.

  Frames: planar x-z; x forward along the floor, z along its normal. A slope is a tilt of gravity
  (the floor stays flat), so leg angles are measured from the floor normal as in the theory.
  Coordinates: qpos = [hip x, hip z, pitch of leg1 (= its absolute angle theta, positive when the
  hip is ahead of that leg's foot), hip joint q = theta_leg1 - theta_leg2 (axis -y)]. The hip
  motor acts on q: with leg1 in stance it is the paper's u_H, with leg2 in stance -u_H.

  Point masses: each leg body carries its mass at (0, 0, -b) with a small rotational inertia
  leg_inertia = 1e-4 kg m^2 about its own centre of mass (MuJoCo needs a non-zero inertia on a
  moving body); the theory and the nonlinear reference read it from the compiled model and include
  it (about 1e-5 of the walker's inertia). The hip mass is a welded body with 1e-9 kg m^2.

  Feet: a sphere of radius r centred on the leg axis at l - r from the hip is exact for planar
  rolling (only its lower arc ever touches). No geom other than the feet collides with the floor;
  the feet never collide with each other (contype 2 / conaffinity 0 on feet, floor 0 / 2).

  Level-ground swing-foot clearance (model assumption): with equal legs the swing foot is below
  the ground line whenever |theta2| < |theta1| (mid-swing). The simulation therefore switches the
  swing foot's collision off (geom_contype = 0) from the impact that lifts it until the impact
  posture is near: after T_set for the output-following gait, and for passive walking once the
  swing foot is ahead of the hip and above the floor. This stands in for the foot clearance a
  real biped gets from knees or a retracting foot, which the paper's model also ignores.

  Contact settings (shared/spec/asano.md, measured here by tests/test_biped_mujoco.py):
  timestep 2e-4, implicitfast, elliptic cone, condim 3, solref = (2 timestep, 10),
  solimp = (0.9, 0.9999, 1e-5, 0.5, 2), friction 1. Impacts then last about 1 ms and match the
  rigid, inelastic, hip-locked impact map (38) to better than 0.1%.
-->
<mujoco model="semicircular_biped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2e-4" integrator="implicitfast" cone="elliptic" gravity="0 0 -9.81"/>
  <size memory="4M"/>
  <custom>
    <numeric name="alpha" data="0.2"/>
  </custom>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <default>
    <geom solref="4e-4 10" solimp="0.9 0.9999 1e-5 0.5 2" condim="3" friction="1 0.005 0.0001"/>
    <default class="visual">
      <geom contype="0" conaffinity="0" mass="0" rgba="0.3 0.4 0.8 1"/>
    </default>
    <default class="foot">
      <geom type="sphere" contype="2" conaffinity="0" mass="0" rgba="0.8 0.5 0.2 0.6"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 -3 4" dir="0 1 -1"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="2" rgba="0.85 0.85 0.8 1"/>
    <body name="leg1" pos="0 0 0">
      <joint name="rootx" type="slide" axis="1 0 0"/>
      <joint name="rootz" type="slide" axis="0 0 1"/>
      <joint name="leg1_pitch" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 -0.5" mass="5" diaginertia="1e-4 1e-4 1e-4"/>
      <geom name="leg1_rod" class="visual" type="capsule" fromto="0 0 0 0 0 -0.8" size="0.015"/>
      <geom name="foot1" class="foot" pos="0 0 -0.8" size="0.2"/>
      <body name="hip" pos="0 0 0">
        <inertial pos="0 0 0" mass="10" diaginertia="1e-9 1e-9 1e-9"/>
        <geom name="hip_vis" class="visual" type="sphere" size="0.05" rgba="0.8 0.2 0.2 1"/>
      </body>
      <body name="leg2" pos="0 0 0">
        <joint name="hip" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 -0.5" mass="5" diaginertia="1e-4 1e-4 1e-4"/>
        <geom name="leg2_rod" class="visual" type="capsule" fromto="0 0 0 0 0 -0.8" size="0.015" rgba="0.3 0.7 0.4 1"/>
        <geom name="foot2" class="foot" pos="0 0 -0.8" size="0.2"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- locking the hip through the impact takes ~1000 N m for ~1 ms (largest command on the
         shipped scenarios 1171 N m, T_set = 0.5 s); the range is 2.5x that (tests/test_envs.py) -->
    <motor name="hip" joint="hip" gear="1" ctrlrange="-3000 3000"/>
  </actuator>
</mujoco>
