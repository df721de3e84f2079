"""``simulate``, ``spectrum``, ``orbit`` and the sweeps over one operating point."""
