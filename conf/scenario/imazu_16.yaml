# @package _global_
# Imazu case 16: 3 target ships (compass courses 045, 090, 270; own ship 000), on open water.
#   usv-train +scenario=imazu_16    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 16
