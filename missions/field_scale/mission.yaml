# field_scale: what the operator knows about the single-node problem flown by a real aircraft.
# Same problem as missions/single_node at 18x the distances (see world.yaml for the scaling):
# loiter radius r = v/omega = 18 m/s / 20 deg/s = 51.57 m, acceptance radius 18 x 1 m = 18 m,
# data requirement 2.0e+8 bit (25 MB at beta = 1 MHz). The assumed node position is the true one
# rounded to 1 m (GPS-surveyed node). d_max = 2 x one Reference tour (~6.7 km, ~6 minutes).
# The geofence keeps every waypoint within 600 m of the origin and inside the mesa's flat top.
version: 1
name: field-scale
origin: {lat_deg: 40.1306, lon_deg: -105.2444, alt_m: 1700.0}
altitude_m: 100.0
start_m: [-360.0, 0.0]
end_m: [360.0, 0.0]
nodes:
  - {id: n1, assumed_position_m: [2.0, 81.0], req_bits: 2.0e+8}
order: given
reference_factor: 2.0
loiter_radius_m: 51.566
loiter_clockwise: true
acceptance_radius_m: 18.0
reward:
  rho: 3.0
geofence:
  polygon_m: [[-500.0, -400.0], [500.0, -400.0], [500.0, 400.0], [-500.0, 400.0]]
  max_radius_m: 600.0
world: world.yaml
learner:
  waypoint_sigma_m: 18.0   # sigma_w = 1 m at paper scale, x18
  waypoint_step_m: 9.0     # alpha_w = 0.5 m at paper scale, x18
seed: 1
