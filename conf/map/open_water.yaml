# Open water for the Imazu cases: the paper's 1.6 km square of 5 m cells, no obstacles, the own
# ship starting 120 cells (600 m) south of the centre heading north, the goal as far north of it.
name: open_water
start: [160.0, 40.0]
goal: [160.0, 280.0]
