"""uav-torchrl: quadrotor gate racing from LiDAR point clouds (PyBullet + TorchRL).

Importing the package registers the Gymnasium id ``uav_torchrl/GateRace-v0``.
"""

import gymnasium

ENV_ID = "uav_torchrl/GateRace-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="uav_torchrl.envs.gate_race:GateRaceEnv")

__version__ = "0.1.0"
