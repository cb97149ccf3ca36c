# @package track
# 12 gates on an ellipse (25 x 15 m) at 2 m, flown counter-clockwise; about 128 m a lap.
# Schema: docs/interfaces.md (name, start, gates[x, y, z, yaw_deg, size]); yaw_deg = flight direction.
name: soccer_easy
start: {x: -8.0, y: -15.0, z: 0.1, yaw_deg: 0.0}
gates:
- {x: 0.0, y: -15.0, z: 2.0, yaw_deg: -0.0, size: 1.6}
- {x: 12.5, y: -12.99, z: 2.0, yaw_deg: 19.1, size: 1.6}
- {x: 21.65, y: -7.5, z: 2.0, yaw_deg: 46.1, size: 1.6}
- {x: 25.0, y: 0.0, z: 2.0, yaw_deg: 90.0, size: 1.6}
- {x: 21.65, y: 7.5, z: 2.0, yaw_deg: 133.9, size: 1.6}
- {x: 12.5, y: 12.99, z: 2.0, yaw_deg: 160.9, size: 1.6}
- {x: 0.0, y: 15.0, z: 2.0, yaw_deg: 180.0, size: 1.6}
- {x: -12.5, y: 12.99, z: 2.0, yaw_deg: -160.9, size: 1.6}
- {x: -21.65, y: 7.5, z: 2.0, yaw_deg: -133.9, size: 1.6}
- {x: -25.0, y: 0.0, z: 2.0, yaw_deg: -90.0, size: 1.6}
- {x: -21.65, y: -7.5, z: 2.0, yaw_deg: -46.1, size: 1.6}
- {x: -12.5, y: -12.99, z: 2.0, yaw_deg: -19.1, size: 1.6}
