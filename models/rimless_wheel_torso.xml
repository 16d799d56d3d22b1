<!--
  Underactuated rimless wheel with torso (Asano, seed 002, Fig. 1), planar in the x-z plane.

  8 spokes (alpha = pi/4), hub point mass M = 2 kg, leg length l = 1 m (hub to ground with a
  vertical spoke: spoke to foot centre l - r plus foot radius r), torso inertia I = 1 kg m^2
  about the hub joint with its centre of mass at the hub, level ground (slope via gravity tilt,
  parameter 'slope'). Generalized coordinates: hub x, hub z, wheel angle phi (hinge about +y:
  positive = rolling forward towards +x), torso angle relative to the wheel q_t (hinge about +y).
  Spoke k points along R_y(phi + k alpha) (0, 0, -1): its angle from the floor normal is
  phi + k alpha, positive when the hub is ahead of its foot (the paper's theta1). The absolute
  torso angle is theta2 = phi + q_t. The single motor on the torso joint has gear -1 so that
  ctrl = u of eq. (1): +u on the wheel (theta1), -u on the torso (theta2). The torque is limited
  to +-3000 N m: the torso-locking torque in the impact step is ~1e3 N m for one physics step.

  Deviations from the paper's point-foot model, all read back from the compiled model by the
  nonlinear reference (theory.rimless_wheel, WheelParams.foot_radius / wheel_inertia):
  - sphere feet of radius r = 0.005 m (centre at l - r from the hub), rolling contact;
  - wheel inertia J = 1e-3 kg m^2 about the hub (a tiny J plus the large locking torque leaks
    through the soft contact as slip);
  - the torso has a nominal mass of 1e-6 kg at the hub (MuJoCo needs positive body mass).

  Contact / integration settings (measured on this machine, mujoco 4.0.1; see
  shared/spec/asano.md for the traps): timestep 2e-4 s, implicitfast, elliptic cones,
  condim 3, friction 1.5 (the gait's demand is < 1 for T_set >= 0.5 s),
  solref = (4e-4, 10) = (2 timestep, overdamped: default contacts make the impact last ~40 ms
  and dampratio 1 bounces), solimp = (0.9, 0.9999, 1e-5, 0.5, 2) (stiff almost at once).
  Only feet collide, and only with the floor. Measured by tests/test_rimless_mujoco.py.

  Measured at T_set = 0.7 s against the nonlinear reference of this geometry (mean impact
  ratio v+/v- vs its R-bar, limit-cycle v-, finite-difference Q-bar; mujoco 4.0.1):
    these settings                               ratio +0.06 %  v- -0.024 %  Q-bar +0.0004
    foot radius 0.002 m                          ratio +0.03 %  v- -0.028 %  Q-bar -0.0003
    friction 1.0                                 ratio +0.06 %  v- -0.025 %  Q-bar +0.0001
    MuJoCo default solimp (0.9 0.95 0.001)       ratio +0.10 %  v- -0.028 %  Q-bar +0.0001
    timestep 1e-3 (solref 2e-3 10)               ratio +38 % (impact spread over ms) v- -0.13 %
    default solref 0.02 1 + default solimp       ratio +24 % (impact lasts ~40 ms) Q-bar -0.012
    dampratio 1                                  the stance foot slips (status 'slip')
  The -0.024 % limit-cycle bias is MuJoCo's first-order integration error: -0.048 / -0.024 /
  -0.012 % at timestep 4e-4 / 2e-4 / 1e-4 s (solref 2 timestep), tested.
-->
<mujoco model="rimless_wheel_torso">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2e-4" integrator="implicitfast" cone="elliptic" gravity="0 0 -9.81"/>
  <size memory="2M"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <default>
    <geom contype="0" conaffinity="0" density="0"/>
    <default class="spoke"><geom type="capsule" size="0.01" rgba="0.3 0.3 0.35 1"/></default>
    <default class="foot">
      <geom type="sphere" size="0.005" contype="1" conaffinity="0" condim="3"
            friction="1.5 0.005 0.0001" solref="4e-4 10" solimp="0.9 0.9999 1e-5 0.5 2"
            rgba="0.8 0.2 0.2 1"/>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.7 0.7 0.7"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
  </asset>
  <worldbody>
    <light pos="0 -3 4" dir="0 1 -1"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0"
          conaffinity="1" condim="3" friction="1.5 0.005 0.0001" solref="4e-4 10"
          solimp="0.9 0.9999 1e-5 0.5 2"/>
    <body name="hub" pos="0 0 1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="wheel" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="2" diaginertia="1e-3 1e-3 1e-3"/>
      <camera name="track" mode="trackcom" pos="0 -4 0" xyaxes="1 0 0 0 0 1"/>
      <geom name="spoke0" class="spoke" fromto="0 0 0 -0 0 -0.995"/>
      <geom name="spoke1" class="spoke" fromto="0 0 0 -0.703571247281 0 -0.703571247281"/>
      <geom name="spoke2" class="spoke" fromto="0 0 0 -0.995 0 -6.09261782576e-17"/>
      <geom name="spoke3" class="spoke" fromto="0 0 0 -0.703571247281 0 0.703571247281"/>
      <geom name="spoke4" class="spoke" fromto="0 0 0 -1.21852356515e-16 0 0.995"/>
      <geom name="spoke5" class="spoke" fromto="0 0 0 0.703571247281 0 0.703571247281"/>
      <geom name="spoke6" class="spoke" fromto="0 0 0 0.995 0 1.82778534773e-16"/>
      <geom name="spoke7" class="spoke" fromto="0 0 0 0.703571247281 0 -0.703571247281"/>
      <geom name="foot0" class="foot" pos="-0 0 -0.995"/>
      <geom name="foot1" class="foot" pos="-0.703571247281 0 -0.703571247281"/>
      <geom name="foot2" class="foot" pos="-0.995 0 -6.09261782576e-17"/>
      <geom name="foot3" class="foot" pos="-0.703571247281 0 0.703571247281"/>
      <geom name="foot4" class="foot" pos="-1.21852356515e-16 0 0.995"/>
      <geom name="foot5" class="foot" pos="0.703571247281 0 0.703571247281"/>
      <geom name="foot6" class="foot" pos="0.995 0 1.82778534773e-16"/>
      <geom name="foot7" class="foot" pos="0.703571247281 0 -0.703571247281"/>
      <body name="torso" pos="0 0 0">
        <joint name="torso" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="1e-6" diaginertia="1 1 1"/>
        <geom name="torso" type="capsule" fromto="0 0 0 0 0 0.6" size="0.03"
              rgba="0.2 0.4 0.8 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- ctrlrange: 3x the largest command of the output-following controller on the shipped
         scenarios (1024 N m, the torso-locking torque of an impact step at T_set = 0.5 s;
         tests/test_envs.py checks it), so no shipped result saturates -->
    <motor name="u" joint="torso" gear="-1" ctrlrange="-3000 3000"/>
  </actuator>
</mujoco>
