# @package track
# Held out: drawn by hand, never trained on (docs/held_out_tracks.md).
# A loop smaller than any the generator makes (radius 11 m; its radii are 14-26 m), 11 gates 6.2 m apart, heights 1.2-2.8 m.
# Schema: docs/interfaces.md (name, start, gates[x, y, z, yaw_deg, size]); yaw_deg = flight direction.
name: tight_loop
start: {x: -8.00, y: -13.00, z: 0.1, yaw_deg: 0.0}
gates:
- {x: 0.00, y: -13.00, z: 2.00, yaw_deg: 0.0, size: 1.6}
- {x: 5.95, y: -11.25, z: 1.27, yaw_deg: 32.7, size: 1.6}
- {x: 10.01, y: -6.57, z: 1.40, yaw_deg: 65.5, size: 1.6}
- {x: 10.89, y: -0.43, z: 2.23, yaw_deg: 98.2, size: 1.6}
- {x: 8.31, y: 5.20, z: 2.79, yaw_deg: 130.9, size: 1.6}
- {x: 3.10, y: 8.55, z: 2.43, yaw_deg: 163.6, size: 1.6}
- {x: -3.10, y: 8.55, z: 1.57, yaw_deg: -163.6, size: 1.6}
- {x: -8.31, y: 5.20, z: 1.21, yaw_deg: -130.9, size: 1.6}
- {x: -10.89, y: -0.43, z: 1.77, yaw_deg: -98.2, size: 1.6}
- {x: -10.01, y: -6.57, z: 2.60, yaw_deg: -65.5, size: 1.6}
- {x: -5.95, y: -11.25, z: 2.73, yaw_deg: -32.7, size: 1.6}
