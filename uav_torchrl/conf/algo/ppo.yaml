# @package algo
# ClipPPOLoss + GAE + Adam (uav_torchrl/algo/config.py: PPOParams).
lr: 0.0003
clip_epsilon: 0.2
epochs: 8
minibatch_size: 1024
gamma: 0.99
lmbda: 0.95
entropy_coeff: 0.0
critic_coeff: 0.5
max_grad_norm: 1.0
normalize_advantage: true
anneal_lr: false
critic_loss: smooth_l1
anchor_coeff: 0.0            # > 0: KL to the policy PPO started from (the imitated one), on PPO's states
