# @package rival
# The baseline racer (AirSim Drone Racing Lab style): a timed spline through the gate centres.
enabled: true
mode: auto                   # auto: replay a recorded flight when it is the same every episode; live | replay
max_speed: 10.0              # m/s
max_accel: 5.0               # m/s^2, tangential and centripetal together
laps: 2                      # then it leaves the field
start_offset: [0.0, -2.0, 0.0]  # m from the agent's start, in the start-yaw frame (x ahead, y left)
position_gain: 3.0           # 1/s, pull back onto the path
lookahead_s: 0.25            # s, velocity feed-forward look-ahead (the velocity loop's lag)
yaw_gain: 3.0                # 1/s
obstacle_margin_m: 1.2       # m, the path's clearance from an obstacle's footprint (sim/detour.py)
climb_fraction: 0.2          # the path's climb waypoint, at the first gate's height, this far along the way to it
