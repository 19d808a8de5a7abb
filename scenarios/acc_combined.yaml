# The paper's quantitative ACC study: all seven drive cycles, each over its own window,
# for both vehicles, three slopes and the four ACC algorithms (24 runs).
kind: acc
cycle: [HWFET, EUDC, INDIA_HWY, INDIA_URBAN, MANHATTAN, NYCC, NYCTRUCK]
window: paper
weights: acc_2024
# The paper's method, as the reference ran it (docs/method.md, "The paper's settings"); our
# improvements are switched on in paper_ours.yaml.
acc:
  opening_decel_mps2: null   # no gentle opening: the penalty alone opens the start gap (decision 9)
  elastic_end: false         # EMATO-B/-R end targets are hard bounds (decision 9)
sweep:
  vehicle: [sedan, truck]
  slope: [flat, rolling, steep]
  algorithm: [Quintic, EMATO-B, EMATO-R, EMATO-V]
