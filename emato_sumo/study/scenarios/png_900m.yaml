# The paper's pulse-and-glide case study: truck, flat road, 900 m at 20 m/s, CC / Quintic-E / EMATO.
# Replanned every 150 m (docs/method.md, decision 12).
kind: png
vehicle: truck
slope: flat
weights: png           # (0, 1e-4, 1e-4, 1e-4, 35)
stop:
  distance_m: 900
sweep:
  algorithm: [CC, Quintic-E, EMATO]
