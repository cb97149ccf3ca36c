# @package track
# Held out: drawn by hand, never trained on (docs/held_out_tracks.md).
# A long oval closed by two hairpins (two gates each, ~9 m radius) and heights from 1.5 to 3.5 m.
# Schema: docs/interfaces.md (name, start, gates[x, y, z, yaw_deg, size]); yaw_deg = flight direction.
name: hairpins
start: {x: -37.59, y: -17.47, z: 0.1, yaw_deg: -18.4}
gates:
- {x: -30.00, y: -20.00, z: 2.00, yaw_deg: -18.4, size: 1.6}
- {x: -10.00, y: -22.00, z: 2.50, yaw_deg: -2.9, size: 1.6}
- {x: 10.00, y: -22.00, z: 3.00, yaw_deg: 2.9, size: 1.6}
- {x: 30.00, y: -20.00, z: 3.50, yaw_deg: 18.4, size: 1.6}
- {x: 40.00, y: -12.00, z: 2.50, yaw_deg: 65.6, size: 1.6}
- {x: 40.00, y: 2.00, z: 2.00, yaw_deg: 114.4, size: 1.6}
- {x: 30.00, y: 10.00, z: 2.00, yaw_deg: 158.2, size: 1.6}
- {x: 10.00, y: 14.00, z: 1.50, yaw_deg: 174.3, size: 1.6}
- {x: -10.00, y: 14.00, z: 2.00, yaw_deg: -174.3, size: 1.6}
- {x: -30.00, y: 10.00, z: 2.50, yaw_deg: -158.2, size: 1.6}
- {x: -40.00, y: 2.00, z: 3.00, yaw_deg: -114.4, size: 1.6}
- {x: -40.00, y: -12.00, z: 2.50, yaw_deg: -65.6, size: 1.6}
