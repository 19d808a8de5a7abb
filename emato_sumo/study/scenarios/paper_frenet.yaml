# The paper's quantitative Frenet study (Table V): 2 vehicles x 3 slopes x 6 algorithms (36 runs).
kind: frenet
weights: holistic
stop:
  distance_m: 2200
sweep:
  vehicle: [sedan, truck]
  slope: [flat, rolling, steep]
  algorithm: [QF-V, QF-M, QF-E, EMATO-FV, EMATO-FM, EMATO-FE]
