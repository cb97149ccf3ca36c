# @package env
# The gate-race task: physics, drone, controller, action scaling, episode rules.
# Schema and defaults: uav_torchrl/envs/config.py (EnvParams); a test keeps this file equal to them.
world:
  physics_hz: 240            # PyBullet step rate
  control_hz: 20             # agent action rate; physics_hz must be a multiple
  field_size: [105.0, 68.0]  # football pitch (m)
  gate_bar_width: 0.15       # gate frame bar, in the gate plane (m)
  gate_depth: 0.15           # gate frame thickness along the flight direction (m)
  takeoff_height: 0.5        # ground contact is a crash once the drone climbed this far above its spawn (m)
  wind:
    enabled: false
    steady: [0.0, 0.0, 0.0]  # m/s, world frame
    gust_sigma: 1.0          # m/s, Ornstein-Uhlenbeck gusts per axis
    gust_time_constant: 2.0  # s
drone:                       # a 0.8 kg 5-inch racer
  mass: 0.8                  # kg
  arm_length: 0.109          # m, centre to rotor (X layout)
  inertia: [0.0035, 0.0035, 0.006]  # kg m^2
  kf: 8.47e-09               # thrust per rpm^2 (N)
  km: 2.12e-10               # yaw torque per rpm^2 (N m)
  thrust_to_weight: 4.2      # sets the maximum motor speed
  motor_time_constant: 0.02  # s, first-order motor lag
  drag_xy: 0.1               # N/(m/s), body-frame linear drag
  drag_z: 0.15
  body_size: [0.3, 0.3, 0.08]  # collision box (m)
controller:                  # cascaded: velocity PI -> attitude -> body rates -> mixer, at physics rate
  velocity_p: 4.0
  velocity_i: 1.0
  vertical_p: 5.0
  attitude_p: 12.0
  yaw_p: 4.0
  rate_p: 30.0
  yaw_rate_p: 10.0
  max_tilt_deg: 60.0
  max_body_rate: 8.0         # rad/s
  integral_limit: 3.0        # m/s^2
action:
  max_speed: 15.0            # m/s at |(vx, vy, vz)| = 1; the commanded speed is clipped to this norm
  max_yaw_rate: 3.0          # rad/s at yaw action 1
laps: 1                      # terminate after this many laps
max_distance: 30.0           # m from the next gate: farther terminates ("lost")
time_limit_s: 300.0          # the seed paper's timer (truncation)
max_steps: null              # truncation; null = time_limit_s * control_hz
spawn: start                 # start (the paper) | random_segment
start_jitter: {position_m: 0.0, yaw_deg: 0.0}
gate_jitter: {position_m: 0.0, yaw_deg: 0.0}
gate_scales: [1.0]           # per episode, every gate's opening x one of these, drawn uniformly
observed_gates: 2            # next gates in the state vector
state_frame: body            # body | heading (the action's frame: velocity and gates turned by the yaw alone)
track_file: null             # a track YAML that replaces the `track` group
