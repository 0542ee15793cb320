# @package _global_
# Reward ablation: the paper's five reward terms taken literally (section 3.2.2) instead of the
# default shaped reward; compare with the default run to see the circling the literal terms invite.
#   usv-train +experiment=paper_reward
defaults:
  - override /reward: paper
