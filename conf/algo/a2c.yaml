# The paper's full Actor-Critic baseline (Table 4): A2C with GAE, from TorchRL parts.
# Schema and field notes: usv_rl.algos.a2c.A2CConfig. The policy is TanhNormal on the
# continuous action (env=kinematic / fossen3dof) and categorical on env=discrete5.
defaults:
  - a2c_schema
  - _self_

name: a2c
hidden_sizes: [256, 256]   # actor 19-256-256-(2 loc + 2 scale | 5 logits); critic 19-256-256-1
activation: tanh           # relu | tanh | elu
init_scale: 1.0            # policy std (before tanh) where the net's scale output is 0
min_scale: 1.0e-4
lr: 1.0e-3                 # the paper's learning rate (section 3.2.3), one Adam for both nets
anneal_lr: false           # true: lr decays linearly to 0 at lr_annealing_frames
lr_annealing_frames: 1000000
max_grad_norm: 0.5         # null: no clipping
updates_per_batch: 1       # gradient steps on each whole on-policy batch
gamma: 0.99
gae_lambda: 0.95
normalize_advantage: true
entropy_coef: 0.01
critic_coef: 0.5
critic_loss: l2            # l2 | smooth_l1 | l1
samples_mc_entropy: 1      # TanhNormal entropy is estimated by sampling
num_envs: 16
frames_per_batch: 1024     # 64 steps per boat per batch
init_random_frames: 0
