# The paper's quantitative Frenet study (Table V): 2 vehicles x 3 slopes x 6 algorithms (36 runs).
kind: frenet
weights: holistic
# The paper's method, as the reference ran it (docs/method.md, "The paper's settings"); our
# improvements are switched on in paper_ours.yaml.
reference:
  unchecked_retiming: true   # EMATO-F's re-timed waypoints are not checked again (decision 15)
# The reference's candidate grids (lateral -5 ... +4, no close-following ACC candidates;
# decisions 14, 24) were set in its chord-parameter coordinate (decision 5): they are switched
# with that coordinate, not here (docs/method.md section 7.6).
stop:
  distance_m: 2200
sweep:
  vehicle: [sedan, truck]
  slope: [flat, rolling, steep]
  algorithm: [QF-V, QF-M, QF-E, EMATO-FV, EMATO-FM, EMATO-FE]
