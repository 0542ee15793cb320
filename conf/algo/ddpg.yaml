# DDPG as in the paper (sections 2.1, 3.2.2, 3.2.3; Algorithm 1), from TorchRL parts.
# Schema and field notes: usv_rl.algos.ddpg.DDPGConfig.
defaults:
  - ddpg_schema
  - _self_

name: ddpg
hidden_sizes: [256, 256]   # actor 19-256-256-2 (tanh); critic (19+2)-256-256-1
actor_lr: 1.0e-3
critic_lr: 1.0e-3
gamma: 0.99
tau: 0.005                 # soft update, eq. (4)
batch_size: 256
buffer_size: 1000000
n_steps: 8                 # 8-step macro reward (section 3.2.2); 1 = plain DDPG
replay: prioritized        # uniform | prioritized | prioritized_sequences
alpha: 0.6
beta: 0.4
beta_final: 1.0
beta_annealing_frames: 200000
slice_len: 8
ou_theta: 0.15
ou_sigma: 0.2
ou_sigma_min: 0.05
ou_dt: 1.0
ou_annealing_frames: 150000
num_envs: 16
frames_per_batch: 1024
init_random_frames: 10240
utd_ratio: 0.25
