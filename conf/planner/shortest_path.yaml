# The exact shortest path: visibility graph over the inflated rectangles' corners + Dijkstra.
name: shortest_path
