# expect: radio.p_max_w: write 1.5e+2
version: 1
name: bad-world
origin: {lat_deg: 40.13, lon_deg: -105.24, alt_m: 1690.0}
start_m: [-20.0, 0.0]
end_m: [20.0, 0.0]
radio: {p_max_w: 1.5e2}
nodes:
  - {id: n1, position_m: [1.0, 2.0], dipole: [0.0, 0.0, 1.0], req_bits: 20.0}
