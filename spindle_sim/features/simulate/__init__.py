"""``simulate``, ``spectrum``, ``orbit``: one operating point (the sweeps are
:mod:`spindle_sim.features.sweeps`)."""
