# Same keys as a JSON map file; name and start_heading_deg are optional.
size: [64, 48]
cell_size_m: 5.0
start: [4.5, 4.5]
goal: [58.0, 40.0]
obstacles:
  - [20, 0, 26, 30]
  - [38, 18, 44, 48]
  - [50, 5, 60, 10]
