# @package track
# Held out: drawn by hand, never trained on (docs/held_out_tracks.md).
# Climbs and dives 1.0-1.5 m at every gate, from 1.2 m up to 5.0 m and back (the generator keeps gates within 1.5-4.0 m).
# Schema: docs/interfaces.md (name, start, gates[x, y, z, yaw_deg, size]); yaw_deg = flight direction.
name: stairs
start: {x: -36.91, y: -13.97, z: 0.1, yaw_deg: -30.3}
gates:
- {x: -30.00, y: -18.00, z: 1.20, yaw_deg: -30.3, size: 1.6}
- {x: -14.00, y: -22.00, z: 2.60, yaw_deg: -7.1, size: 1.6}
- {x: 2.00, y: -22.00, z: 4.00, yaw_deg: 3.6, size: 1.6}
- {x: 18.00, y: -20.00, z: 5.00, yaw_deg: 18.4, size: 1.6}
- {x: 32.00, y: -12.00, z: 3.50, yaw_deg: 56.3, size: 1.6}
- {x: 34.00, y: 4.00, z: 2.20, yaw_deg: 105.9, size: 1.6}
- {x: 24.00, y: 16.00, z: 1.20, yaw_deg: 148.4, size: 1.6}
- {x: 8.00, y: 20.00, z: 2.60, yaw_deg: 172.9, size: 1.6}
- {x: -8.00, y: 20.00, z: 4.00, yaw_deg: -172.9, size: 1.6}
- {x: -24.00, y: 16.00, z: 5.00, yaw_deg: -153.4, size: 1.6}
- {x: -36.00, y: 6.00, z: 3.50, yaw_deg: -120.3, size: 1.6}
- {x: -38.00, y: -8.00, z: 2.20, yaw_deg: -76.0, size: 1.6}
