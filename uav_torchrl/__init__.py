"""uav-torchrl: quadrotor gate racing from LiDAR point clouds (PyBullet + TorchRL).

Importing the package registers the Gymnasium id ``uav_torchrl/GateRace-v0``: ``gymnasium.make`` gives one
``GateRaceEnv``, ``gymnasium.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point")`` N of
them in one PyBullet world (``GateRaceVecEnv``).
"""

import gymnasium

ENV_ID = "uav_torchrl/GateRace-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="uav_torchrl.envs.gate_race:GateRaceEnv",
                       vector_entry_point="uav_torchrl.envs.batch:make_vec")

__version__ = "0.1.0"
