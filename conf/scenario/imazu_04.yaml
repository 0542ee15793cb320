# @package _global_
# Imazu case 4: 1 target ship (compass courses 045; own ship 000), on open water.
#   usv-train +scenario=imazu_04    (encoding: docs/imazu.md)
defaults:
  - override /map: open_water

traffic:
  mode: imazu
  case: 4
