# expect: name: missing required key
version: 1
origin: {lat_deg: 40.13, lon_deg: -105.24, alt_m: 1690.0}
altitude_m: 3.0
start_m: [-20.0, 0.0]
end_m: [20.0, 0.0]
reference_factor: 2.0
nodes:
  - {id: n1, assumed_position_m: [1.0, 2.0], req_bits: 20.0}
