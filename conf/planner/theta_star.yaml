# Any-angle Theta* on the same grid as A*.
name: theta_star
# 3 cells more clearance where the map allows it (the follower cuts corners and drifts).
margin_cells: 3.0
