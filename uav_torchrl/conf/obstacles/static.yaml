# @package _global_
# Static obstacles (sim/obstacles.py): pillars, panels and boxes standing on the legs of the lap, a new
# layout every episode, seen only by the LiDAR; wind gusts on, as in every obstacle task.
obstacles:
  kind: static
  count: 4                       # per episode, each on a different leg of the lap
  shapes: [pillar, panel, box]   # drawn uniformly
  radius_m: [0.3, 0.8]           # pillar and sphere radius, half a box's side
  panel_width_m: [1.5, 3.0]
  height_above_line_m: [1.0, 3.0]  # how far a static body reaches above the line it blocks
  lateral_offset_m: 0.3          # its centre is at most this far off the leg's straight line
  gate_clearance_m: 3.0          # from any gate centre to its footprint (horizontal)
  motions: [periodic, straight]  # dynamic only
  max_speed: 4.0                 # m/s, dynamic only
  amplitude_m: [1.5, 3.0]        # half the sweep, dynamic only
  cross_angle_deg: 30.0          # the sweep is turned 90 +- this from the leg, dynamic only
  moving_fraction: 0.5           # the chance that an obstacle moves, mixed only
env:
  world:
    wind:
      enabled: true
