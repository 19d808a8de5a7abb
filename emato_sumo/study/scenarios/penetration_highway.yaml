# Mixed highway traffic (issue 27): a stream of trucks enters the longer three-lane highway
# (three_lane_long, the paper's curve laid end to end twice) at 1 200 veh/h on each of the three
# lanes for 60 s, Poisson arrivals (random headways drawn with traffic.seed), each inserted at
# SUMO's departSpeed "max" in its own lane; a share p of them (by order of entry, the
# interleaving rule) are egos of EMATO-FM or QF-M, the others SUMO's default driver (Krauss,
# sigma 0.5, tau 1 s, LC2013 lane changing). Every vehicle leaves the run at 800 m; the run
# lasts 105 s, so that every vehicle that entered has driven the whole section (800 m at the
# desired 70 km/h: 41 s). The stream is measured at 200 m (upstream) and 750 m (downstream:
# throughput, travel time). The section and the inflow's 60 s are what fits the 15-minute
# budget with --jobs 2 (docs/studies.md); the road is 7.6 km for longer studies.
# 4 shares x 2 algorithms x 2 slopes = 16 runs, one seed (42); docs/studies.md gives the
# measured results, the time and a quick form:
#   python -m emato_sumo scenarios/penetration_highway.yaml --set traffic.inflow.duration_s=30 \
#     --set stop.time_s=75 --set sweep.slope=[flat] --set sweep.algorithm=[EMATO-FM] \
#     --set sweep.frenet.penetration.share=[0,0.25]
kind: frenet
vehicle: truck
weights: holistic
traffic:
  inflow:
    vehicles_per_hour_per_lane: 1200
    duration_s: 60
    depart_lane: each
    depart_speed: max
    headways: random
    leave_at_m: 800
    upstream_m: 200
    downstream_m: 750
frenet:
  penetration:
    share: 0
    placement: interleaved
stop:
  time_s: 105
sweep:
  slope: [flat, rolling]
  algorithm: [EMATO-FM, QF-M]
  frenet.penetration.share: [0, 0.1, 0.25, 0.5]
