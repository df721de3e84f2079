"""spindle_sim: vibration of a motorized-spindle rotor-bearing system with bearing fits.

SI units inside (m, N, kg, s, rad, K); um, rpm and g mm only at the edges, named in the
parameter (``clearance_um``, ``speed_rpm``). Imports point one way: ros and cli -> io, plots ->
core; ``spindle_sim.core`` imports no rclpy, mcap or matplotlib.

=============================  ==========================================================
module                         responsibility
=============================  ==========================================================
``core.params``                frozen SI dataclasses, config loader, the one input validator
``core.clearance``             outer-ring clearance fit: thermal clearance, vector contact
                               force of the bore (Eqs. 1-5), outer-ring stiffness (Fig. 3)
``core.interference``          inner-ring interference fit: Jones ball model, Hertz
                               constants, inner-ring stiffness (Eqs. 7-17, Fig. 6)
``core.stiffness``             both sides' support stiffness and damping, tables (Eqs. 6, 18)
``core.calibrate``             fits what the paper leaves unknown to Figs. 3 and 6
``core.dynamics``              6-DOF Eq. (19) with the vector bore contact; compiled RK4,
                               Poincare kernel, parallel balanced sweeps, equilibrium, modes
``core.analysis``              spectra, exact harmonics, orbits, Poincare classification,
                               sweeps, bifurcation, steady runs
``core.measure``               median-averaging filter, ranges, model-vs-measurement errors
``io.cdr`` / ``io.msgdefs``    numpy CDR for the published types; rosbag2-style schemas
``io.mcap_writer`` / ``_reader`` / ``recover``   rosbag2-compatible MCAP, crash recovery
``io.csv_import``              measured vibrometer data from CSV exports and MCAP topics
``plots``                      matplotlib figures (Agg), ``ax=None``, return the figure
``figures``                    every paper-figure analogue and the paper-vs-model table
``measured``                   ``analyze`` / ``compare`` of recorded and measured files
``cli``                        ``spindle-sim`` subcommands, ``main(argv) -> int``
``clitools``                   strict ``--json`` output (NaN as null), one-line error text
=============================  ==========================================================
"""

__version__ = '0.1.0'
