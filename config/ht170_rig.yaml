# The paper's test rig as a model file: the HT-170-20000-11 motorized spindle of the paper's
# Section 4 (Research for the bearing fit effect on the vibration characteristics of spindle
# rotor-bearing system), in SI units. Every command takes it with --config; the node as
# model_config. The physical data are those of config/spindle_model.yaml (the same spindle),
# with the rig's bearing fits and their ISO 286 tolerance classes added (section fits).
#
# Conditions of the rig's measurement (paper Sec. 4; notes, not model inputs):
# - speeds 1000-20000 rpm; a laser vibrometer at the shaft end, sampling at 100 kHz, looking
#   from the ground (it sees the shaft relative to the floor, not to the housing)
# - the measured amplitude-vs-speed curve (Fig. 22) peaks in 6000-8000 rpm ("first-order
#   critical speed") and 12000-14000 rpm ("second-order critical speed")
# - the measured amplitudes themselves are not in our material: nothing here is tuned to them
# - clearance "about 6 um", interference "about 10 um": nominal values; the classes below
#   allow 0-16 um radial clearance at both bores and -9..13 / -14..13 um diametral
#   interference at the shaft seats (negative: a clearance, outside the interference model)
# - preload 450 N, force-controlled; front pair 7009C, rear pair 7008C, back to back
# - the spindle's water cooling and its thermal state during the run are not reported: the
#   temperature rises below are the packaged model's (calibrated to Figs. 3 and 6)


materials:
  GCr15:          # bearing rings and balls; ~AISI 52100 (notes, "Materials")
    E: 208.0e9          # Pa
    nu: 0.3
    rho: 7800.0         # kg/m^3
    alpha: 12.5e-6      # 1/K
  steel_45:       # rotor and pedestal; ~C45 (notes, "Materials")
    E: 210.0e9
    nu: 0.28
    rho: 7850.0
    alpha: 11.6e-6

bearings:
  # FAG HR 1 catalogue rows (notes, "Missing inputs"); Z, Dw, dm inverted from ISO 281 / ISO 76
  # ratings (notes); groove curvature ratios are common defaults (notes).
  7009C:
    bore_d: 0.045             # m, d
    outer_D: 0.075            # m, D
    width_B: 0.016            # m
    n_balls: 16
    ball_d: 9.525e-3          # m, Dw
    pitch_d: 0.060            # m, dm
    f_i: 0.52
    f_o: 0.53
    contact_angle_deg: 15.0   # nominal (C series)
    Cr: 27.5e3                # N, dynamic rating (catalogue; not used by the model)
    C0r: 21.2e3               # N, static rating (catalogue; not used by the model)
  7008C:
    bore_d: 0.040
    outer_D: 0.068
    width_B: 0.015
    n_balls: 17
    ball_d: 7.938e-3
    pitch_d: 0.054
    f_i: 0.52
    f_o: 0.53
    contact_angle_deg: 15.0
    Cr: 20.4e3
    C0r: 16.0e3

spindle:
  ring_material: GCr15
  ball_material: GCr15
  shaft_material: steel_45
  pedestal_material: steel_45
  front_bearing: 7009C        # left support in Eq. (19) (paper Sec. 3, Sec. 4)
  rear_bearing: 7008C         # right support
  bearings_per_support: 2     # paper: "double rows" of each type (Sec. 4)
  # Eqs. (6)/(18): how the two bearings of one support combine. "parallel": side by side, they
  # share the displacement and the load, K = 2k (notes, point 3). "paper": K = k^2/(2k) = k/2
  # exactly as printed (each bearing then carries the whole support load, as springs in series).
  combination: parallel
  # Eq. (16) gyroscopic moment, outer raceway control (lambda_i = 0, lambda_o = 2, Harris'
  # form). "magnitude": M_g = J |w_R| w_m sin(beta) > 0, as most Jones codes, the notes'
  # independent check and (by its Fig. 6) the paper use. "signed": Harris' signed spin speed,
  # M_g < 0, the sense an Euler-equation check of the ball supports (MODEL.md): 8-19 % softer.
  gyroscopic_moment: magnitude
  rotor_mass: 4.42            # kg, m_r (paper Sec. 2.3)
  outer_ring_mass_left: 0.36  # kg, m_bL (paper)
  outer_ring_mass_right: 0.27 # kg, m_bR (paper)
  rotor_load_share_left: 0.5  # fraction of rotor weight on the front support (bearing
                              # positions are in the lost Table 2: equal split assumed)
  unbalance: 20.0e-6          # kg m (20 g mm, paper Sec. 3.4)
  unbalance_phase_deg: 0.0    # the unbalance's angle ahead of the shaft's angle reference (the
                              # vibrometer's runout track); the paper gives none; calibrate fits
  preload: 450.0              # N, axial, force-controlled (paper Sec. 4)
  gravity: 9.81               # m/s^2
  shaft_length_Ls: 0.30       # m, L_s of Eq. (8): not given (Table 2 lost); spindle-like guess
  pedestal_length_Lp: 0.30    # m, L_p of Eq. (8): same. Under a force-controlled preload the
                              # axial offset u_a is absorbed by the axial equilibrium (MODEL.md)

clearance_contact:
  # Eq. (3) read with Palmgren's line-contact exponent 10/9 (notes, point 1).
  exponent: 1.1111111111111112   # 10/9
  # k of Eq. (3), N/(rad m^(10/9)): calibrated, together with the pedestal temperature rise below,
  # to Fig. 3 (161.91 kN/mm at 0 um and 64.87 kN/mm at 10 um, 7009C, 10000 rpm). Written by
  # `python -m spindle_sim.core.paper_fit` (MODEL.md, Calibration).
  k_line: 6.9044e8

damping:
  # Paper Sec. 2.3, read as the notes (point 5) say: C_r = eta K_r / omega, C_b = beta_b K_b.
  inner_loss_factor: 0.01     # eta, dimensionless
  outer_beta: 0.25e-5         # s

temperatures:
  # Temperature rises above ambient, K, at the reference speed; at other speeds
  # dT(n) = dT_ref (n / n_ref)^exponent (the paper takes them from a thermal model it does not
  # give; an exponent below 1 follows friction heat ~ n^(5/3) against convection growing with n).
  reference_speed_rpm: 10000.0
  exponent: 0.8
  pedestal: 7.165       # K, calibrated with k_line to Fig. 3 (see above)
  outer_ring: 8.0       # K, assumed: the outer ring sits in the water-cooled pedestal
  # inner ring, balls and shaft: one rise, calibrated to Fig. 6 (222.3 / 245.14 kN/mm at 2 / 20 um:
  # the two relative errors made equal and opposite). It comes out below the outer ring's.
  inner_ring: 5.32      # K, calibrated
  ball: 5.32            # K, = inner ring
  shaft: 5.32           # K, = inner ring

fits:
  # Nominal fits (paper Sec. 4): what every command uses when no --clearance-um /
  # --interference-um is given. C_0 is radial (ring-to-bore gap when concentric), Delta I
  # diametral (MODEL.md, "Displacements: diametral or radial").
  clearance_um: 6.0             # "about 6 um"
  interference_um: 10.0         # "about 10 um"
  bearings:
    # ISO 286-2 deviations, um, of the hole and of the shaft of each seat. At the shaft seat
    # the inner-ring bore is the hole; at the bore seat the outer ring's outside diameter is
    # the shaft. (Rolling-bearing rings are made to ISO 492, not ISO 286; the paper writes
    # the ring's class as h5 / H5 / H6 and that is what is written here.) derived: what the
    # classes allow, checked by the loader: radial clearance C_0 = (hole - shaft) / 2 at the
    # bore, diametral interference Delta I = shaft - hole at the shaft seat.
    7009C:                      # front pair
      shaft: {diameter_mm: 45, fit: H5/k5, hole_um: [0, 11], shaft_um: [2, 13]}
      bore: {diameter_mm: 75, fit: H6/h5, hole_um: [0, 19], shaft_um: [-13, 0]}
      derived: {clearance_um: [0, 16], interference_um: [-9, 13]}
    7008C:                      # rear pair
      shaft: {diameter_mm: 40, fit: H6/k5, hole_um: [0, 16], shaft_um: [2, 13]}
      bore: {diameter_mm: 68, fit: H6/h5, hole_um: [0, 19], shaft_um: [-13, 0]}
      derived: {clearance_um: [0, 16], interference_um: [-14, 13]}
