# Two walls crossing the whole map, each with one 40-cell (200 m) gap at opposite ends: the boat
# must zig-zag north through the first gap and south through the second.
name: channel
start: [30.0, 160.0]
goal: [290.0, 160.0]
obstacles:
  # west wall (x 100-110), gap at y 230-270
  - [100, 0, 110, 230]
  - [100, 270, 110, 320]
  # east wall (x 210-220), gap at y 50-90
  - [210, 0, 220, 50]
  - [210, 90, 220, 320]
