# A map from a JSON or YAML file with the keys size, cell_size_m, start, goal, obstacles
# (optional: start_heading_deg, name), e.g. `map=file map.path=tests/data/map_example.json`.
defaults:
  - schema
  - _self_

source: file
path: null
clearance_cells: 1.0
