# The paper's ACC case study (Figs. 4-5): a truck behind the HWFET cycle on the rolling road, EMATO-R.
# See docs/method.md, decisions 6-9.
kind: acc
vehicle: truck
slope: rolling
cycle: HWFET
window: paper          # 12 s to 750 s: 7 380 steps of 0.1 s
algorithm: EMATO-R
weights: acc_2024      # (w_v, w_a, w_b, w_j, w_f) = (0, 14.51, 14.51, 1.16, 38.91)
# The paper's method, as the reference ran it (docs/method.md, "The paper's settings").
acc:
  initial_gap_m: paper       # 14.25 m for HWFET, the reference's effective start
  opening_decel_mps2: null   # no gentle opening: the penalty alone opens the start gap (decision 9)
  elastic_end: false         # EMATO-B/-R end targets are hard bounds (decision 9); an unreachable one falls back
