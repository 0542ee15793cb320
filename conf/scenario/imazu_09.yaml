# @package _global_
# Imazu case 9: 2 target ships (compass courses 330, 270; own ship 000), on open water.
#   usv-train +scenario=imazu_09    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 9
