# @package _global_
# Imazu case 12: 3 target ships (compass courses 180, 315, 350; own ship 000), on open water.
#   usv-train +scenario=imazu_12    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 12
