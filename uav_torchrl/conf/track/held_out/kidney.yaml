# @package track
# Held out: drawn by hand, never trained on (docs/held_out_tracks.md).
# A bean: the north side bends inwards (a concave bay the generator's star-shaped loops never make).
# Schema: docs/interfaces.md (name, start, gates[x, y, z, yaw_deg, size]); yaw_deg = flight direction.
name: kidney
start: {x: -36.45, y: -11.27, z: 0.1, yaw_deg: -36.3}
gates:
- {x: -30.00, y: -16.00, z: 2.00, yaw_deg: -36.3, size: 1.6}
- {x: -10.00, y: -22.00, z: 2.50, yaw_deg: -8.5, size: 1.6}
- {x: 10.00, y: -22.00, z: 2.50, yaw_deg: 8.5, size: 1.6}
- {x: 30.00, y: -16.00, z: 2.00, yaw_deg: 36.3, size: 1.6}
- {x: 40.00, y: 0.00, z: 2.50, yaw_deg: 86.4, size: 1.6}
- {x: 32.00, y: 16.00, z: 3.00, yaw_deg: 137.7, size: 1.6}
- {x: 18.00, y: 20.00, z: 3.00, yaw_deg: -161.6, size: 1.6}
- {x: 8.00, y: 8.00, z: 2.00, yaw_deg: -155.2, size: 1.6}
- {x: -8.00, y: 8.00, z: 2.00, yaw_deg: 155.2, size: 1.6}
- {x: -18.00, y: 20.00, z: 3.00, yaw_deg: 161.6, size: 1.6}
- {x: -32.00, y: 16.00, z: 3.00, yaw_deg: -137.7, size: 1.6}
- {x: -40.00, y: 0.00, z: 2.50, yaw_deg: -86.4, size: 1.6}
