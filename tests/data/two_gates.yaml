# Two gates straight ahead of a hovering start: the easy setting of the training test.
name: two_gates
start: {x: 0.0, y: 0.0, z: 2.0, yaw_deg: 0.0}
gates:
  - {x: 8.0, y: 0.0, z: 2.0, yaw_deg: 0.0, size: 1.6}
  - {x: 16.0, y: 0.0, z: 2.0, yaw_deg: 0.0, size: 1.6}
