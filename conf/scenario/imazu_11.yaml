# @package _global_
# Imazu case 11: 2 target ships (compass courses 090, 330; own ship 000), on open water.
#   usv-train +scenario=imazu_11    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 11
