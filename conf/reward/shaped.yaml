# The default: the paper's terms made unfarmable (fields and weights: usv_rl/rewards.py).
# Potential-based distance shaping telescopes to (d_start - d_end) / step over an episode; the
# angle terms are cos - 1 <= 0 (penalties only); a small cost per step makes a shorter path
# strictly better; a cost of 3 on each turn start (once per counted turn) buys the paper's few
# turns; a collision costs 5 (the paper: 2), more than a turn start, so that cutting a corner
# never pays over one more turn (README, "The reward").
