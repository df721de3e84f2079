"""The physics core: SI units, numpy/scipy/numba only, never rclpy, mcap or matplotlib."""

# the rotor model of the vibrometer paths (node, simulate, recordings) unless one is asked for:
# the flexible rotor, measured at the shaft end as the paper's rig was. The lumped model stays
# the default of the paper-figure analyses (sweeps, fit design), where it is the paper's model.
# Here, not in rotor.py, so that the command line's --help need not import numpy; the values
# stand in the defaults table (params.DEFAULTS, stdlib only), which says why they differ.
from .params import DEFAULTS as _DEFAULTS

DEFAULT_ROTOR = _DEFAULTS['rotor_model'].node
SWEEP_ROTOR = _DEFAULTS['sweep_rotor_model'].command
