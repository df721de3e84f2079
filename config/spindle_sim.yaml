# Parameters of the spindle_sim node (spindle_node), the same values as its embedded defaults
# (spindle_sim/ros/params.py; test/test_node.py keeps the two equal). Load with
#   spindle_node --ros-args --params-file config/spindle_sim.yaml
# Doubles must be written with a decimal point (6000.0, not 6000): ROS parameter types are strict.
# Units are in the names; ranges are checked at start-up and on every change by the core's
# validator (the spindle-sim CLI's messages). (read-only): fixed at start-up.
/**:
  ros__parameters:
    # operating point; changes apply while running (speed ramps, stiffness follows)
    speed_rpm: 6000.0                     # rpm, 0 to 24000
    clearance_um: 4.0                     # um, 0 to 30: outer ring in the pedestal bore
    interference_um: 2.0                  # um, 0 to 30: inner ring on the shaft
    unbalance_gmm: 20.0                   # g mm, 0 to 2000
    preload_n: 450.0                      # N, 10 to 5000, axial
    temperature_scale: 1.0                # 0 to 3, factor on config/spindle_model.yaml's rises
    spindle_acceleration_rpm_s: 2000.0    # rpm/s, 1 to 100000: ramp rate of speed changes
    start: equilibrium                    # equilibrium | centre (read-only)
    # timing
    sample_rate_hz: 100000.0              # Hz, 1000 to 1e6 (read-only): vibrometer sampling
    publish_rate_hz: 100.0                # Hz, 10 to 1000: blocks per simulated second
    decimated_rate_hz: 1000.0             # Hz, 10 to 100000 (read-only)
    wideband_rate_hz: 4000.0              # Hz, 10 to 100000 (read-only)
    real_time_factor: 1.0                 # 0 to 100; 0 = as fast as possible
    # spectrum and diagnostics
    spectrum_window: hann                 # hann | flattop | boxcar
    spectrum_size: 16384                  # samples, 64 to 262144
    spectrum_rate_hz: 2.0                 # spectra per simulated second, 0.01 to 50
    amplitude_limit_um: 10.0              # um 0-peak, 0 to 1000: WARN above
    critical_speed_margin: 0.05           # 0 to 0.5: WARN when 1X is this close to a mode
    # recording to MCAP (rosbag2 format); empty path = off, a change finalizes the file
    record_path: ''                       # a .mcap file, or a folder for time-stamped files
    record_topics: ''                     # comma-separated, empty = every published topic
    record_compression: none              # none | zstd | lz4
    rotor_model: flexible                 # flexible | lumped (read-only)
    integrator: auto                      # auto | exponential | rk4 (read-only)
    probe_station: ''                     # '' = the model's default station (read-only)
    model_config: ''                      # spindle model YAML; '' = the packaged one (read-only)
    frame_id: spindle_shaft_end           # (read-only)
    scenario_file: ''                     # scenario YAML (config/scenarios/) played from the start (read-only)
    # the laser vibrometer model (spindle_sim/core/vibrometer.py explains the values)
    vibrometer:
      runout_um: 0.25                     # um, 0 to 100: 1X eccentricity of the track
      speckle_um: 0.03                    # um, 0 to 10: 1X speckle; order h gets speckle_um / h
      speckle_harmonics: 10               # 1 to 100
      noise_floor_pm_rthz: 100.0          # pm/sqrt(Hz), 0 to 1e6: white noise density
      bandwidth_hz: 20000.0               # Hz, 10 to 0.45 sample_rate_hz: low-pass -3 dB
      filter_order: 4                     # 1 to 8, Butterworth
      resolution_nm: 1.0                  # nm, 0 to 1000: quantization step
      range_um: 50.0                      # um, 0.01 to 10000: output clipped to +-range
      seed: 0                             # 0 to 2147483647
      runout_enabled: true
      speckle_enabled: true
      noise_enabled: true
      lowpass_enabled: true
      quantization_enabled: true
      clipping_enabled: true
