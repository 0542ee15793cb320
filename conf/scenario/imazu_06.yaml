# @package _global_
# Imazu case 6: 2 target ships (compass courses 350, 315; own ship 000), on open water.
#   usv-train +scenario=imazu_06    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 6
