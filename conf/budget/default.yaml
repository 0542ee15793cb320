# The default budget (see README): each learner's own frames (algo.total_frames), at most 15
# minutes of training, a greedy check every 5 iterations, stopping at the first that meets the
# target. Fields: usv_rl/budget.py, BudgetConfig.
