# The default budget (see README): each learner's own frames (algo.total_frames), at most 15
# minutes of training, greedy checks at the learner's own cadence (algo.eval_every), stopping at
# the first that meets the target on its own starts and on new ones (budget.confirm_checks), the
# final evaluation with the best check's policy. Fields: usv_rl/budget.py, BudgetConfig.
