# @package rival
# No rival drone.
defaults:
  - spline
  - _self_
enabled: false
