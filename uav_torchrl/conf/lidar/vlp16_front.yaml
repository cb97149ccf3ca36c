# @package lidar
# Forward-facing 16-channel pattern (VLP-16 vertical FOV), 48 rays per channel over 90 deg: 768 rays.
channels: 16
rays_per_channel: 48
vertical_fov_deg: [-15.0, 15.0]
horizontal_fov_deg: 90.0
range_min: 0.3               # m; rays start outside the drone's own body
range_max: 40.0              # m
rate_hz: null                # scans per second (must divide env.world.control_hz); null: one per control step
noise:
  enabled: true
  range_sigma: 0.03          # m, Gaussian range noise
  dropout: 0.01              # probability that a return is lost
  spurious: 0.002            # probability of a return at a random range
