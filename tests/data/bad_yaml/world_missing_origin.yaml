# expect: origin: missing required key
version: 1
name: bad-world
start_m: [-20.0, 0.0]
end_m: [20.0, 0.0]
aircraft: {speed_mps: 1.0}
nodes:
  - {id: n1, position_m: [1.0, 2.0], dipole: [0.0, 0.0, 1.0], req_bits: 20.0}
