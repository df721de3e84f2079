"""spindle_sim: vibration of a motorized-spindle rotor-bearing system with bearing fits.

SI units inside (m, N, kg, s, rad, K); um, rpm and g mm only at the edges, named in the
parameter (``clearance_um``, ``speed_rpm``). Layers, imports pointing down only:
``features`` / ``ros`` -> ``engine`` -> ``io``, ``core``. ``core`` imports no rclpy, mcap,
matplotlib or argparse; ``engine`` and ``interface`` no rclpy; ``ros`` is the only rclpy
importer; in ``features`` only ``cli`` and ``plots`` modules import argparse or matplotlib
(tests check all of it). The picture is in docs/architecture.md.

==============================  ========================================================
module                          responsibility
==============================  ========================================================
``interface``                   the node's topics (name, type, QoS, units, rate) and frame: one
                                rclpy-free table for node, recorder, replay and tests
``warmup``                      ``python -m spindle_sim.warmup``: fills numba's cache
``core.params``                 frozen SI dataclasses, config loader, input and run checks
                                and their messages (um, rpm: the user's units), the one
                                table of defaults (node vs commands, and why)
``core.clearance``              outer-ring clearance fit: thermal clearance, vector contact
                                force of the bore (Eqs. 1-5), outer-ring stiffness (Fig. 3)
``core.interference``           inner-ring interference fit: Jones ball model, Hertz
                                constants, inner-ring stiffness (Eqs. 7-17, Fig. 6)
``core.stiffness``              both sides' support stiffness and damping (Eqs. 6, 18)
``core.paper_fit``              fits what the paper leaves unknown to Figs. 3 and 6
``core.rotor``                  the rotor-model interface, its shared behaviour, registry
``core.lumped``                 the paper's 6-DOF rotor (Eq. 19) as a rotor model
``core.dynamics``               its compiled kernels: RK4 blocks, Poincare and tail runs,
                                equilibrium, linearisation, step limits
``core.flexible``               the default rotor: shaft finite elements, Craig-Bampton
                                reduction, kernels, Campbell diagram (its own table)
``core.flexible.exponential``   the flexible rotor's exponential Adams integrator (modal)
``core.analysis``               spectra, streaming harmonic fits and orbit extents,
                                Poincare classification, sweeps, steady runs
``core.signals``                median-averaging filter, ranges, model-vs-measurement errors
``core.vibrometer``             the laser vibrometer: runout, speckle, noise, low-pass,
                                quantization, clipping; the decimation filter
``core.readout``                the vibrometer's chain fused in one compiled pass
``core.bearing_faults``         BPFO, BPFI, BSF, FTF from the Jones contact angles; the
                                defect force pulses (load zone, slip)
``core.envelope``               band-pass, Hilbert envelope, envelope spectrum, matches
``core.order_tracking``         1X / 2X against speed of a run-up, critical speeds
``engine``                      the simulation engine shared by node, headless and CLI
                                (its own table: settings, point, integrator, worker, measurement,
                                diagnostics, messages, pipeline, sinks, headless)
``io.cdr`` / ``io.msgdefs``     numpy CDR for the published types; rosbag2-style schemas
``io.mcap_writer`` / ``_reader`` / ``recover``   rosbag2-compatible MCAP, crash recovery
``io.csv_import``               measured vibrometer data from CSV exports and MCAP topics
``io.columns``                  CSV / NPY / NPZ columns written as they come
``io.playback``                 recordings and measured CSV as blocks to replay
``ros.node``                    the ``spindle_sim`` node: parameters, publishers, sink
``ros.params``                  ParameterDescriptors from the engine's spec table
``ros.messages``                received rclpy messages back to arrays
``ros.types``                   rclpy message classes and QoS from the table's words
``ros.replay``                  ``spindle_replay``: recordings and measured data replayed
``ros.entry``                   console-script entry points, quiet about stop signals
``ros.ament_index``             the editable install registered in the ament index (no rclpy)
``cli``                         ``spindle-sim``: the subcommand registry (``cli``), shared
                                flags (``cli.flags``), strict JSON and errors
                                (``cli.output``)
``features.plots``              matplotlib helpers shared by the features (Agg, ``ax=None``);
                                each feature's own figures in its ``plots``
``features.simulate``           ``simulate``, ``spectrum``, ``orbit``: one operating point
``features.sweeps``             ``poincare``, ``bifurcation``, ``fitmap``: sections over
                                operating points (``compute``: cases, phase trajectory;
                                ``plots``: the sweep-only figures)
``features.figures``            the paper-figure analogues, the paper-vs-model table,
                                ``fig22``, ``campbell`` (``cli``, ``compute``, ``plots``:
                                the Campbell diagram's too)
``features.measured``           ``analyze`` / ``compare`` of recorded and measured files,
                                ``analyze --envelope`` / ``--runup`` (``monitoring``),
                                ``bearing-frequencies`` (``cli``, ``compute``, ``plots``)
``features.calibrate``          ``calibrate``: measured features and critical speeds, the
                                model's side, global stage and least squares, verdict,
                                intervals, identifiability (``cli``, ``compute``, ``plots``)
``features.stiffness``          ``stiffness``: support stiffness curves against the fits
``features.recover``            ``recover``: MCAP crash recovery from the command line
``features.design``             ``fit-design`` over clearance x interference x speed (its own
                                table)
==============================  ========================================================
"""

__version__ = '0.1.0'


def one_blas_thread() -> None:
    """Run numpy's and scipy's BLAS (OpenBLAS) on one thread in this process, unless
    OPENBLAS_NUM_THREADS is set already: every matrix here is small (the flexible rotor's full
    FE model is ~150 x 150, the harmonic fits' normal equations 9 x 9), and BLAS threads on such
    sizes only cost (0.7 s of CPU per reduction on a loaded 2-core machine, against 3 ms on one
    thread). Called by the programs (``spindle-sim``, ``spindle_node``, ``spindle_replay``)
    before numpy is imported, so that they all run their linear algebra the same way (a node
    recording and ``simulate --out`` give the same samples, bit for bit); no effect once numpy
    is loaded."""
    import os
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
