# No experiment tracking: make_logger returns a NullLogger.
defaults:
  - schema
  - _self_

backend: none
