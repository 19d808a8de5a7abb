# The paper's quantitative Frenet study: 2 vehicles x 3 slopes x 6 algorithms (36 runs).
kind: frenet
weights: holistic
# The paper's method, as the reference ran it (docs/method.md, "The paper's settings"); our
# improvements are switched on in paper_ours.yaml.
frenet:
  recheck_retimed: false     # EMATO-F's re-timed waypoints are not checked again (decision 15)
  acc_min_gap_m: null        # the reference's ACC candidates only (decision 24)
  lateral_offsets_m: [-5, -4, -3, -2, -1, 0, 1, 2, 3, 4]  # the reference's grid (decision 14)
stop:
  distance_m: 2200
sweep:
  vehicle: [sedan, truck]
  slope: [flat, rolling, steep]
  algorithm: [QF-V, QF-M, QF-E, EMATO-FV, EMATO-FM, EMATO-FE]
