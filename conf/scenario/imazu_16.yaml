# @package _global_
# Imazu case 16: 3 target ships (compass courses 045, 090, 270; own ship 000), on open water.
#   usv-train +scenario=imazu_16    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

env:
  speed_control: true  # a course change or a speed reduction, as rules 8 and 16 allow
traffic:
  mode: imazu
  case: 16
