# @package track
# 12 gates on a lobed loop with heights from 1.3 to 3.7 m and tighter turns.
# Schema: docs/interfaces.md (name, start, gates[x, y, z, yaw_deg, size]); yaw_deg = flight direction.
name: soccer_medium
start: {x: -8.0, y: -25.6, z: 0.1, yaw_deg: -0.0}
gates:
- {x: 0.0, y: -25.6, z: 2.5, yaw_deg: -0.0, size: 1.6}
- {x: 15.0, y: -17.32, z: 3.54, yaw_deg: 44.5, size: 1.6}
- {x: 18.71, y: -7.2, z: 3.54, yaw_deg: 49.1, size: 1.6}
- {x: 30.0, y: 0.0, z: 2.5, yaw_deg: 54.0, size: 1.6}
- {x: 33.26, y: 12.8, z: 1.46, yaw_deg: 130.9, size: 1.6}
- {x: 15.0, y: 17.32, z: 1.46, yaw_deg: 177.2, size: 1.6}
- {x: 0.0, y: 14.4, z: 2.5, yaw_deg: 180.0, size: 1.6}
- {x: -15.0, y: 17.32, z: 3.54, yaw_deg: -177.2, size: 1.6}
- {x: -33.26, y: 12.8, z: 3.54, yaw_deg: -130.9, size: 1.6}
- {x: -30.0, y: 0.0, z: 2.5, yaw_deg: -54.0, size: 1.6}
- {x: -18.71, y: -7.2, z: 1.46, yaw_deg: -49.1, size: 1.6}
- {x: -15.0, y: -17.32, z: 1.46, yaw_deg: -44.5, size: 1.6}
