# The exact shortest path: visibility graph over the inflated rectangles' corners + Dijkstra.
name: shortest_path
# The exact path at the map's clearance: the lower bound, no margin.
margin_cells: 0.0
