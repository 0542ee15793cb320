# No experiment tracking: make_logger returns a NullLogger.
backend: none
