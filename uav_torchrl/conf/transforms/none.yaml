# @package _global_
# No point-cloud transforms (state-only policies).
transforms: []
