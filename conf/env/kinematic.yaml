# The paper's simulation step (section 3.3): turn by steer * 30 deg, then advance 5 cells (25 m);
# 16 range beams of 60 cells, the 19-D observation and the last turn's sign, 500 steps.
# Fields: usv_rl/env.py, EnvConfig.
