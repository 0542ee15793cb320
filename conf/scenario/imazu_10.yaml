# @package _global_
# Imazu case 10: 2 target ships (compass courses 270, 015; own ship 000), on open water.
#   usv-train +scenario=imazu_10    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 10
