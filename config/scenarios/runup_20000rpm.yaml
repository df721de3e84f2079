# Run-up from 1000 to 20000 rpm at 1000 rpm/s, a dwell, and the coast-down at 1000 rpm/s.
# For order tracking: spindle-sim analyze run.mcap --runup --output bode.png --waterfall wf.png
name: runup-20000rpm
description: run-up 1000 -> 20000 rpm and coast-down to 1000 rpm, 1000 rpm/s each way
duration_s: 42.0
parameters:
  speed_rpm: 1000.0
  # a precision spindle balanced to G0.4 at 20000 rpm (e = 0.19 um on 4.4 kg): the rings stay
  # in their bore contact and the 1X resonance stands out; with the default 20 g mm they bounce
  # in their clearance (/diagnostics: quasi-periodic/chaotic) and 1X is not a resonance curve
  unbalance_gmm: 0.8
steps:
  - at_s: 0.5
    speed: {to_rpm: 20000.0, rate_rpm_s: 1000.0}    # reaches 20000 rpm at 19.5 s
  - at_s: 21.5                                       # 2 s dwell at 20000 rpm
    speed: {to_rpm: 1000.0, rate_rpm_s: 1000.0}     # back at 1000 rpm at 40.5 s
