# The outer ring's clearance fit opening by fretting at 10000 rpm, through the fit window:
# 0 -> 20 um in 60 s (time compressed: 1200 um/h; a real bore wears over months). Watch the
# 1X / 2X amplitudes and the motion class of /diagnostics change as the ring loosens.
name: clearance-drift-10000rpm
description: clearance growing 0 -> 20 um by fretting at 10000 rpm (1200 um/h, time compressed)
duration_s: 64.0
parameters:
  speed_rpm: 10000.0
  clearance_um: 0.0
steps:
  - at_s: 2.0
    drift: {parameter: clearance_um, rate_per_h: 1200.0, to: 20.0}   # ends at 62 s
