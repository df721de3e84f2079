"""spindle_sim: vibration of a motorized-spindle rotor-bearing system with bearing fits.

SI units inside (m, N, kg, s, rad, K); um, rpm and g mm only at the edges, named in the
parameter (``clearance_um``, ``speed_rpm``). Imports point one way: cli / ros / design ->
engine -> io, core; plots -> core. ``spindle_sim.core``, ``spindle_sim.engine`` and
``spindle_sim.interface`` import no rclpy (a test checks it); ``spindle_sim.ros`` is the only
rclpy importer.

==============================  ========================================================
module                          responsibility
==============================  ========================================================
``interface``                   the node's topics (name, type, QoS, units, rate) and frame: one
                                rclpy-free table for node, recorder, replay and tests
``core.params``                 frozen SI dataclasses, config loader, input and run checks
``core.clearance``              outer-ring clearance fit: thermal clearance, vector contact
                                force of the bore (Eqs. 1-5), outer-ring stiffness (Fig. 3)
``core.interference``           inner-ring interference fit: Jones ball model, Hertz
                                constants, inner-ring stiffness (Eqs. 7-17, Fig. 6)
``core.stiffness``              both sides' support stiffness and damping (Eqs. 6, 18)
``core.calibrate``              fits what the paper leaves unknown to Figs. 3 and 6
``core.rotor``                  the rotor-model interface and its registry
``core.lumped``                 the paper's 6-DOF rotor (Eq. 19) as a rotor model
``core.dynamics``               its compiled kernels: RK4 blocks, Poincare and tail runs,
                                equilibrium, linearisation, step limits
``core.analysis``               spectra, streaming harmonic fits and orbit extents,
                                Poincare classification, sweeps, steady runs
``core.measure``                median-averaging filter, ranges, model-vs-measurement errors
``core.vibrometer``             the laser vibrometer: runout, speckle, noise, low-pass,
                                quantization, clipping; the decimation filter
``core.vibrometer_chain``       the vibrometer's chain fused in one compiled pass
``core.flexible.exponential``   the flexible rotor's exponential Adams integrator (modal)
``core.bearing_faults``         BPFO, BPFI, BSF, FTF from the Jones contact angles; the
                                defect force pulses (load zone, slip)
``core.envelope``               band-pass, Hilbert envelope, envelope spectrum, matches
``core.order_tracking``         1X / 2X against speed of a run-up, critical speeds
``engine``                      the simulation engine shared by node, headless and CLI
                                (its own table: settings, integrator, worker, measurement,
                                diagnostics, messages, simulation, sinks, headless)
``io.cdr`` / ``io.msgdefs``     numpy CDR for the published types; rosbag2-style schemas
``io.mcap_writer`` / ``_reader`` / ``recover``   rosbag2-compatible MCAP, crash recovery
``io.csv_import``               measured vibrometer data from CSV exports and MCAP topics
``io.columns``                  CSV / NPY / NPZ columns written as they come
``io.replay_source``            recordings and measured CSV as blocks to replay
``ros.node``                    the ``spindle_sim`` node: parameters, publishers, sink
``ros.params``                  ParameterDescriptors from the engine's spec table
``ros.messages``                received rclpy messages back to arrays
``ros.types``                   rclpy message classes and QoS from the table's words
``ros.replay``                  ``spindle_replay``: recordings and measured data replayed
``ros.ament_index``             the editable install registered in the ament index (no rclpy)
``design``                      fit design over clearance x interference x speed (its own
                                table)
``plots``                       matplotlib figures (Agg), ``ax=None``, return the figure
``figures``                     every paper-figure analogue and the paper-vs-model table
``measured``                    ``analyze`` / ``compare`` of recorded and measured files
``monitoring``                  ``analyze --envelope`` / ``--runup``: what a recording says
                                of itself, the model's frequencies, Bode, waterfall
``calibration``                 ``calibrate``: measured features and critical speeds, the
                                model's side, global stage and least squares, verdict,
                                intervals, identifiability
``cli``                         ``spindle-sim`` subcommands (``cli.stiffness``,
                                ``cli.dynamics``, ``cli.figures``, ``cli.measured``,
                                ``cli.calibrate``, ``cli.campbell``, ``cli.fig22``,
                                ``cli.recover``, ``cli.faults``)
``clitools``                    strict JSON (NaN as null), one-line file errors, versions
``entry``                       console-script entry points, quiet about stop signals
``warmup``                      ``python -m spindle_sim.warmup``: fills numba's cache
==============================  ========================================================
"""

__version__ = '0.1.0'
