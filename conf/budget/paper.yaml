# The paper's budget (section 3.3): 2000 episodes of at most 500 steps, no early stop.
name: paper
total_frames: 1000000
max_episodes: 2000
checkpoint_every: 50
eval_every: 0
stop_when_solved: false
max_minutes: null  # no time limit
