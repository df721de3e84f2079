"""The simulation engine shared by the ROS node, the headless recorder and the CLI (no rclpy).

=========================  ======================================================================
module                     responsibility
=========================  ======================================================================
``engine.settings``        the parameter table (defaults, ranges, units), the one validator,
                           the frozen SI ``Config`` made of validated values (``configure``)
``engine.point``           one way to run an operating point: the step rule, the system made
                           ready (``prepare_point``), ``run_point`` (calibrate)
``engine.integrator``      blocks of RK4 samples, ramps of speed and fits, changes and retunes
                           at block boundaries, divergence reset
``engine.worker``          the retune worker: rotor systems built off the real-time path
``engine.measurement``     vibrometer, decimation, ring buffer, Poincare points, spectra,
                           snapshot of the amplitudes and the motion class
``engine.diagnostics``     /diagnostics level, message and values from a snapshot
``engine.messages``        every published message as exact CDR bytes
``engine.pipeline``        the engine: threads, pacing, messages to a sink
``engine.sinks``           the MCAP sink and the background (recording) sink
``engine.headless``        the engine at real_time_factor 0: ``simulate``, ``spectrum``,
                           ``orbit`` and ``simulate --out``
``engine.scenario``        scenario YAML: parsed with lines, validated, played at block boundaries
=========================  ======================================================================
"""
