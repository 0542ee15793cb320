# @package _global_
# The Imazu benchmark: trained as +experiment=traffic, then also scored on each of the 22 Imazu
# cases on open water (the sets imazu_01 .. imazu_22, 20 jittered starts each). usv-table4 adds
# A* with velocity-obstacle avoidance (traffic_methods) beside plain A*, blind to traffic.
#   usv-table4 +experiment=imazu
defaults:
  - traffic

budget:
  eval_imazu_cases: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22]
