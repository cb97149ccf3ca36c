name: two_gates
start: {x: 0.0, y: 0.0, z: 2.0, yaw_deg: 0.0}
gates:
  - {x: 8.0, y: 0.0, z: 2.0, yaw_deg: 0.0, size: 1.6}
  - {x: 16.0, y: 3.0, z: 2.0, yaw_deg: 20.0, size: 1.6}
