# The main job: the curved three-lane highway with elevation and 72 traffic vehicles at
# 50/56/60 km/h; the truck starts at s = 100 m in the middle lane with v_d = 70 km/h and
# drives 2 200 m. Compares the mixed quintic Frenet planner with EMATO on top of it.
kind: frenet
vehicle: truck
slope: rolling
weights: holistic
stop:
  distance_m: 2200
sweep:
  algorithm: [QF-M, EMATO-FM]
