# The default budget: what reaches the learning target fastest on a 2-core CPU (see README):
# at most 100k frames, a greedy check every 5 iterations, stopping at the first that meets the
# target. Fields: usv_rl/budget.py, BudgetConfig.
