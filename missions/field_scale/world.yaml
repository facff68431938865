# field_scale: the single_node problem (preset single-node, seed 1) at a real aircraft's scale.
# Scaling: v = 18 m/s and omega = 20 deg/s give r = v/omega = 51.57 m, 18 x the paper's 2.865 m,
# so every distance is x18 (a, c, the node) and flight times match the paper's per unit of
# geometry. The aircraft flies at 100 m (not 18 x 3 = 54 m) for clearance; the weaker signal at
# that height is absorbed by the radio calibration below.
# Radio: P_max = 0.1 W (20 dBm) is P0 at d0 = 1 m, eps = 2.5 as at paper scale, beta = 1 MHz;
# noise_w = 3.0e-7 W is the EFFECTIVE noise (it folds in the ~40 dB free-space loss of the first
# metre), set so the SNR on the loiter circle (~112 m slant range) matches the paper's few dB.
# req = 2.0e+8 bit (25 MB) then needs about eight loiter laps: a Reference tour takes about
# 3 minutes (~3.3 km, ~16 J), and Half-power still saves ~22 % energy for ~1.5x the length
# (like the paper's req = 120 case). Origin: Table Mountain mesa north of Boulder, CO, open and
# flat (a radio quiet zone); approximate coordinates.
version: 1
name: field-scale
origin:
  lat_deg: 40.1306
  lon_deg: -105.2444
  alt_m: 1700.0
radio:
  path_loss_exp: 2.5
  p_max_w: 0.1
  noise_w: 3.0e-07
  bandwidth_hz: 1000000.0
  d0_m: 1.0
  interference_duty: 1.0
  truncated_eligibility: true
  sigmoid_noise: true
aircraft:
  speed_mps: 18.0
  max_turn_rate_dps: 20.0
  altitude_m: 100.0
  dt_s: 0.25
  loiter_clockwise: true
  acceptance_radius_m: 18.0
start_m: [-360.0, 0.0]
end_m: [360.0, 0.0]
nodes:
- id: n1
  position_m: [2.128, 81.083]
  dipole: [0.20386956503292675, -0.8040081368752013, 0.5585768669500668]
  req_bits: 200000000.0
noise_sources: []
