# @package _global_
# The paper's agent literally: its five reward terms as written (section 3.2.2, which pays for
# circling) and its 19-D observation (section 3.2.3), for the reproduction of Table 4 as published:
#   usv-train +experiment=paper_agent
#   usv-table4 +experiment=paper_agent
defaults:
  - paper_observation
  - override /reward: paper
