# @package _global_
# Imazu case 5: 2 target ships (compass courses 180, 270; own ship 000), on open water.
#   usv-train +scenario=imazu_05    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 5
