# Geometry of the flexible rotor (spindle_sim.core.flexible) of the HT-170-20000-11 motorized
# spindle, SI units. The paper's geometry tables (Tables 2/3) are lost: this is a *plausible*
# spindle built from what the paper does give, every value with its source or the reason for the
# assumption. Materials, bearings, fits, masses of the outer rings, the contact law, damping and
# temperatures come from spindle_model.yaml (one source for each number); this file adds only the
# geometry. Nothing here was tuned to the paper's amplitudes. The one rig datum it was checked
# against is Fig. 22's two critical-speed ranges (MODEL.md, "The flexible rotor").
#
# z is the axial coordinate, m, measured from the shaft end the vibrometer looks at (paper Sec. 4:
# "noncontact vibration measurement of the shaft end"): the front (tool) nose, z = 0, towards the
# rear (drive-free) end.

shaft:
  material: steel_45          # paper Sec. 3: rotor of 45 steel
  # [z_start, z_end, outer_d, inner_d], m. Stepped like a grinding/milling spindle of this size:
  # nose and tool interface larger than the front bearing seat, a shoulder behind the front pair,
  # the motor-rotor seat, a step down to the rear bearing seat. The seat diameters are the paper's
  # fits (Sec. 4: front phi45 k5, rear phi40 k5). The through bore (26 mm) is assumed, a drawbar
  # bore being usual in a tool spindle; its size is a guess (with it the motor rotor that the
  # paper's 4.42 kg leaves, 1.1 kg, is ~60 % of a solid steel ring of its size: laminations).
  sections:
    - [0.000, 0.030, 0.056, 0.026]   # nose / tool interface (assumed: 56 mm, 30 mm long)
    - [0.030, 0.078, 0.045, 0.026]   # front bearing seat, phi45 (paper): two 7009C (2 x 16 mm)
                                     # with the locknut ahead of them and a spacer behind
    - [0.078, 0.100, 0.054, 0.026]   # shoulder behind the front pair (assumed)
    - [0.100, 0.220, 0.050, 0.026]   # motor-rotor seat (assumed: 120 mm long, phi50)
    - [0.220, 0.262, 0.046, 0.026]   # step down (assumed)
    - [0.262, 0.300, 0.040, 0.026]   # rear bearing seat, phi40 (paper): two 7008C (2 x 15 mm)
  max_element_length: 0.010   # m: FE mesh (converged: halving it moves the modes < 0.1 %)

bearings:
  # Each bearing of a pair at its own axial station (its row's centre). Pairs back to back,
  # adjacent rings touching: centre distance = ring width B (catalogue, spindle_model.yaml).
  # Front pair 7009C (B = 16 mm) at 38 and 54 mm from the nose: a 22 mm overhang from the nose
  # to the face of the first bearing, usual for a tool spindle of this size (assumed).
  # Rear pair 7008C (B = 15 mm) at the rear seat, 7.5 mm from its ends (assumed).
  front: [0.038, 0.054]
  rear: [0.2695, 0.2845]

disks:
  # Rigid disks (mass, polar and diametral inertia of a hollow cylinder of the given width and
  # diameters about its own centre). Their bore is the shaft's outer diameter there, so they add
  # only what sits on the shaft.
  - name: front_nut           # bearing locknut + tool-interface ring ahead of the front pair
    z: 0.024                  # m, centre (assumed)
    width: 0.012              # m (assumed: a KM9-size locknut, ~12 mm)
    outer_d: 0.068            # m (assumed, KM9 locknut ~ 65-70 mm)
    inner_d: 0.045
    material: steel_45
  - name: motor_rotor         # rotor of the built-in motor (11 kW class, 20000 rpm)
    z: 0.160                  # m: centre of its seat
    width: 0.100              # m (assumed: lamination stack length)
    outer_d: 0.074            # m (assumed: rotor diameter of an 11 kW spindle motor)
    inner_d: 0.050
    # Its mass is what is left of the paper's 4.42 kg rotor (Sec. 2.3) after the shaft and the
    # front nut: "rest" keeps the paper's total exactly; the inertias are then those of a hollow
    # cylinder of that mass and these diameters (a lamination stack is lighter than solid steel).
    mass: rest

total_rotor_mass: 4.42        # kg, m_r of the paper (Sec. 2.3): shaft + disks

# Stations the probe can look at; the first is the default (the vibrometer's, paper Sec. 4).
stations:
  shaft_end: 0.0
  front_bearing: 0.046        # centre of the front pair
  motor_rotor: 0.160
  rear_bearing: 0.277         # centre of the rear pair

unbalance:
  # Planes (z, m) and the share and phase of the model's unbalance (spindle_model.yaml: 20 g mm,
  # paper Sec. 3.4) at each. One plane at the motor rotor by default: the lumped model's
  # unbalance acts on the rotor as a whole, and the motor rotor is its largest mass.
  planes:
    - {z: 0.160, share: 1.0, phase_deg: 0.0}

reduction:
  # The band (Hz) in which the reduced model's frequencies are those of the full FE model within
  # 0.5 % (tested). The shaft modes of the shaft on its inner-ring springs (outer rings held)
  # are kept up to twice this (component-mode-synthesis rule), plus static corrections for
  # gravity and the unbalance planes; the outer rings stay physical. 5 kHz covers 2X at
  # 20000 rpm (667 Hz) eightfold and every ring-in-bore and rigid-rotor mode of the spindle.
  cutoff_hz: 5000.0
