# @package _global_
# Imazu case 14: 3 target ships (compass courses 350, 315, 270; own ship 000), on open water.
#   usv-train +scenario=imazu_14    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 14
