# The paper's pulse-and-glide case study: truck, flat road, 900 m at 20 m/s, CC / Quintic-E / EMATO.
# Replanned every 150 m (docs/method.md, decision 12).
kind: png
vehicle: truck
slope: flat
weights: png           # (0, 1e-4, 1e-4, 1e-4, 35)
# The paper's method, as the reference ran it (docs/method.md, "The paper's settings").
png:
  include_cruise_duration: false  # Quintic-E's grid without T = 7.5 s, the reference's (decision 12)
stop:
  distance_m: 900
sweep:
  algorithm: [CC, Quintic-E, EMATO]
