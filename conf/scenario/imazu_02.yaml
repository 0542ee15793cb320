# @package _global_
# Imazu case 2: 1 target ship (compass courses 270; own ship 000), on open water.
#   usv-train +scenario=imazu_02    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 2
