# @package _global_
# Imazu case 8: 2 target ships (compass courses 180, 090; own ship 000), on open water.
#   usv-train +scenario=imazu_08    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 8
