# The paper's ablation study (Table IV): truck, HWFET, EMATO-R, four weight sets x three slopes.
# See docs/method.md, decision 11.
kind: acc
vehicle: truck
cycle: HWFET
algorithm: EMATO-R
# The paper's method, as the reference ran it (docs/method.md, "The paper's settings"); our
# improvements are switched on in paper_ours.yaml.
acc:
  opening_decel_mps2: null   # no gentle opening: the penalty alone opens the start gap (decision 9)
  elastic_end: false         # EMATO-B/-R end targets are hard bounds (decision 9)
sweep:
  weights: [jerk, general, efficiency, holistic]
  slope: [flat, rolling, steep]
