# The paper's quantitative ACC study (Table III): 7 drive cycles, 2 vehicles x 3 slopes x 4 algorithms.
# Each run drives all seven cycles, each over its own window (24 runs).
kind: acc
cycle: [HWFET, EUDC, INDIA_HWY, INDIA_URBAN, MANHATTAN, NYCC, NYCTRUCK]
window: paper
weights: acc_2024
# The paper's method, as the reference ran it (docs/method.md, "The paper's settings"); our
# improvements are switched on in paper_ours.yaml.
acc:
  opening_decel_mps2: null   # no gentle opening: the penalty alone opens the start gap (decision 9)
  elastic_end: false         # EMATO-B/-R end targets are hard bounds (decision 9); an unreachable one falls back
sweep:
  vehicle: [sedan, truck]
  slope: [flat, rolling, steep]
  algorithm: [Quintic, EMATO-B, EMATO-R, EMATO-V]
