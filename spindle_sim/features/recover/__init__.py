"""``recover``: crash recovery of MCAP recordings."""
