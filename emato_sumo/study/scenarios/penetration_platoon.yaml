# Mixed platoons (issue 27): ten trucks or sedans follow a drive-cycle leader; a share p of
# them is automated (EMATO-R, or SUMO's ACC model with the ACC spacing), the others are
# SUMO's default driver (Krauss, sigma 0.5, tau 1 s). 2 cycles x 2 vehicles x 2 controllers
# x 5 shares = 40 runs, each over the cycle's paper window; fleet.csv and a fleet summary row
# per run. docs/studies.md gives the measured results; a quick form:
#   python -m emato_sumo scenarios/penetration_platoon.yaml --set stop.time_s=60 \
#     --set sweep.vehicle=[truck] --set sweep.cycle=[HWFET] --set sweep.algorithm=[EMATO-R]
kind: acc
slope: flat
window: paper
weights: acc_2024
acc:
  initial_gap_m: target   # the ACC spacing at the leader's start speed, for every vehicle of the platoon
  platoon_size: 10
  penetration:
    share: 0
    placement: interleaved
sweep:
  cycle: [HWFET, NYCC]
  vehicle: [truck, sedan]
  algorithm: [EMATO-R, SUMO-ACC]
  acc.penetration.share: [0, 0.1, 0.2, 0.5, 1]
