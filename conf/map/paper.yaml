# The paper's setting (Sec. 4): the schema's 320x320 grid of 5 m cells, start near one corner, goal
# near the opposite one, axis-aligned rectangular obstacles in the spirit of Figure 4. The line is
# blocked by two central blocks; the shortest obstacle-free route (point boat, 1-cell clearance)
# passes west of them with five turns, about 2250 m long (straight line: 1980 m).
name: paper
start: [20.0, 20.0]
goal: [300.0, 300.0]
obstacles:
  - [90, 110, 170, 230]
  - [150, 90, 230, 170]
  - [35, 45, 105, 75]
  - [225, 240, 290, 270]
  - [20, 110, 60, 150]
  - [30, 265, 75, 300]
  - [140, 250, 185, 290]
  - [120, 20, 165, 55]
  - [200, 60, 235, 110]
  - [260, 120, 300, 165]
  - [230, 15, 285, 45]
  - [285, 200, 315, 230]
