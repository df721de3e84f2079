# An outer-race defect appearing in the front bearing (7009C) at 12000 rpm. Ground truth on
# scenario/events: the defect's time, size and its BPFO / BPFI / BSF / FTF at the speed then.
# spindle-sim analyze run.mcap --envelope --t-start-s 6 finds BPFO (about 1360 Hz) and its
# harmonics; before 5 s (--duration-s 5) there is no line there.
name: outer-race-defect-12000rpm
description: 12000 rpm; a 5 um x 1 mm outer-race defect on the front bearing appears at 5 s
duration_s: 15.0
parameters:
  speed_rpm: 12000.0
steps:
  - at_s: 5.0
    defect: {bearing: 7009C, location: outer, depth_um: 5.0, width_mm: 1.0, slip_percent: 1.0}
  - at_s: 10.0
    unbalance: {add_gmm: 20.0}          # and a balancing mass of 20 g mm lost at 10 s
