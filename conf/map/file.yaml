# A map from a JSON or YAML file with the keys size, cell_size_m, start, goal, obstacles
# (optional: start_heading_deg, name), e.g. `map=file map.path=tests/data/map_example.json`.
source: file
