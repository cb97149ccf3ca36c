"""uav-torchrl: quadrotor gate racing from LiDAR point clouds (PyBullet + TorchRL)."""
