# The paper's quantitative ACC study (Table III): 7 drive cycles, 2 vehicles x 3 slopes x 4 algorithms.
# Each run drives all seven cycles, each over its own window (24 runs).
kind: acc
cycle: [HWFET, EUDC, INDIA_HWY, INDIA_URBAN, MANHATTAN, NYCC, NYCTRUCK]
window: paper
weights: acc_2024
sweep:
  vehicle: [sedan, truck]
  slope: [flat, rolling, steep]
  algorithm: [Quintic, EMATO-B, EMATO-R, EMATO-V]
