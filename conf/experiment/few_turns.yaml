# @package _global_
# The paper map, default shaped reward plus a cost of 2 on every turning step (|dpsi| >= the
# 10-degree turn threshold), and a longer budget. Steering below the threshold stays free, so the
# agent learns to bend its path in gentle arcs: the route to the paper's "3 turns".
#   usv-train +experiment=few_turns
reward:
  turn: -2.0

budget:
  total_frames: 100000
