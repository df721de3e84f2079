"""``poincare``, ``bifurcation`` and ``fitmap``: once-per-revolution sweeps over operating
points (``compute``: the cases and the phase trajectory; ``plots``: the sweep-only figures;
``cli``: flags, JSON and text)."""
