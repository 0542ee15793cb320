# @package _global_
# Imazu case 5: 2 target ships (compass courses 180, 270; own ship 000), on open water.
#   usv-train +scenario=imazu_05    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

env:
  speed_control: true  # a course change or a speed reduction, as rules 8 and 16 allow
traffic:
  mode: imazu
  case: 5
