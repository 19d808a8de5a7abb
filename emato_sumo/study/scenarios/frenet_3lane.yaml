# The main job: the curved three-lane highway with 72 traffic vehicles, QF-M against EMATO-FM.
# Traffic at 50/56/60 km/h; the truck starts at s = 100 m in the middle lane with v_d = 70 km/h and
# drives 2 200 m.
kind: frenet
vehicle: truck
slope: rolling
weights: holistic
stop:
  distance_m: 2200
sweep:
  algorithm: [QF-M, EMATO-FM]
