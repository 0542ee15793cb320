# Any-angle Theta* on the same grid as A*.
name: theta_star
