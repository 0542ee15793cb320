# @package _global_
# The paper's 19-D observation (section 3.2.3) instead of the default's 20-D, which adds the
# previous step's turning sign that the default reward's turn-start cost depends on. With
# reward=paper (no turn-start cost) it is the paper's agent literally:
#   usv-train +experiment=paper_observation
#   usv-train reward=paper +experiment=paper_observation
env:
  observation: [position, yaw_to_goal, ranges]
