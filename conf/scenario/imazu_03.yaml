# @package _global_
# Imazu case 3: 1 target ship (compass courses 000 at 0.5x; own ship 000), on open water.
#   usv-train +scenario=imazu_03    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

env:
  speed_control: true  # a course change or a speed reduction, as rules 8 and 16 allow
traffic:
  mode: imazu
  case: 3
