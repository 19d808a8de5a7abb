# The main job: the curved three-lane highway with 72 traffic vehicles, QF-M against EMATO-FM.
# Traffic at 50/56/60 km/h; the truck starts at s = 100 m in the middle lane with v_d = 70 km/h and
# drives 2 200 m.
kind: frenet
vehicle: truck
slope: rolling
weights: holistic
# The paper's method, as the reference ran it (docs/method.md, "The paper's settings").
reference:
  unchecked_retiming: true   # EMATO-F's re-timed waypoints are not checked again (decision 15)
# The reference's candidate grids (lateral -5 ... +4, no close-following ACC candidates;
# decisions 14, 24) were set in its chord-parameter coordinate (decision 5): they are switched
# with that coordinate, not here (docs/method.md section 7.6).
stop:
  distance_m: 2200
sweep:
  algorithm: [QF-M, EMATO-FM]
