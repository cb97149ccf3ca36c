# @package track
# Held out: drawn by hand, never trained on (docs/held_out_tracks.md).
# Out along the pitch in a zig-zag whose legs cross the gates ~34 deg off their axis (left, right, left...), back on a wide arc.
# Schema: docs/interfaces.md (name, start, gates[x, y, z, yaw_deg, size]); yaw_deg = flight direction.
name: slalom
start: {x: -40.44, y: -9.34, z: 0.1, yaw_deg: -56.3}
gates:
- {x: -36.00, y: -16.00, z: 2.00, yaw_deg: -56.3, size: 1.6}
- {x: -24.00, y: -8.00, z: 2.00, yaw_deg: 0.0, size: 1.6}
- {x: -12.00, y: -16.00, z: 2.50, yaw_deg: 0.0, size: 1.6}
- {x: 0.00, y: -8.00, z: 2.50, yaw_deg: 0.0, size: 1.6}
- {x: 12.00, y: -16.00, z: 2.00, yaw_deg: 0.0, size: 1.6}
- {x: 24.00, y: -8.00, z: 2.00, yaw_deg: 4.8, size: 1.6}
- {x: 36.00, y: -14.00, z: 2.50, yaw_deg: 29.1, size: 1.6}
- {x: 42.00, y: 2.00, z: 3.00, yaw_deg: 101.3, size: 1.6}
- {x: 30.00, y: 16.00, z: 3.00, yaw_deg: 148.0, size: 1.6}
- {x: 10.00, y: 22.00, z: 3.00, yaw_deg: 171.9, size: 1.6}
- {x: -12.00, y: 22.00, z: 3.00, yaw_deg: -165.4, size: 1.6}
- {x: -36.00, y: 10.00, z: 2.50, yaw_deg: -122.3, size: 1.6}
