# The paper's ablation study (Table IV): truck, HWFET, EMATO-R, four weight sets x three slopes.
# See docs/method.md, decision 11.
kind: acc
vehicle: truck
cycle: HWFET
algorithm: EMATO-R
sweep:
  weights: [jerk, general, efficiency, holistic]
  slope: [flat, rolling, steep]
