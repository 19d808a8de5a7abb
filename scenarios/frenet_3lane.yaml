# The main job: the curved three-lane highway with elevation and 72 traffic vehicles at
# 50/56/60 km/h; the truck starts at s = 100 m in the middle lane with v_d = 70 km/h and
# drives 2 200 m. Compares the mixed quintic Frenet planner with EMATO on top of it.
kind: frenet
vehicle: truck
slope: rolling
weights: holistic
# The paper's method, as the reference ran it (docs/method.md, "The paper's settings").
frenet:
  recheck_retimed: false     # EMATO-F's re-timed waypoints are not checked again (decision 15)
  acc_min_gap_m: null        # the reference's ACC candidates only (decision 24)
  lateral_offsets_m: [-5, -4, -3, -2, -1, 0, 1, 2, 3, 4]  # the reference's grid (decision 14)
stop:
  distance_m: 2200
sweep:
  algorithm: [QF-M, EMATO-FM]
