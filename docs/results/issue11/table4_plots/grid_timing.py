"""Time the held-out grid of a final evaluation: 20 panels, each map's straight start-goal line.

    PYTHONPATH=<checkout> python grid_timing.py     # one torch thread, 3 builds, the fastest kept
"""

import time

import numpy as np
import torch

from usv_rl import compose
from usv_rl.evaluation import HELD_OUT, evaluation_sets
from usv_rl.plots import plot_path_grid, save_png

torch.set_num_threads(1)
maps, _ = evaluation_sets(compose([]))[HELD_OUT]
paths = [np.array([m.start, m.goal], dtype=float) for m in maps]
titles = [f"map {i}" for i in range(len(maps))]
builds, saves = [], []
for _ in range(3):
    tick = time.perf_counter()
    fig = plot_path_grid(maps, paths, titles, label="line", suptitle="held-out maps")
    builds.append(time.perf_counter() - tick)
    tick = time.perf_counter()
    save_png(fig, "/tmp/grid_timing.png")
    saves.append(time.perf_counter() - tick)
print(f"{len(maps)} panels: build {min(builds):.2f} s, save {min(saves):.2f} s (fastest of 3)")
