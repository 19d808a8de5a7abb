# The paper's quantitative ACC study: all seven drive cycles, each over its own window,
# for both vehicles, three slopes and the four ACC algorithms (24 runs).
kind: acc
cycle: [HWFET, EUDC, INDIA_HWY, INDIA_URBAN, MANHATTAN, NYCC, NYCTRUCK]
window: paper
weights: acc_2024
sweep:
  vehicle: [sedan, truck]
  slope: [flat, rolling, steep]
  algorithm: [Quintic, EMATO-B, EMATO-R, EMATO-V]
