# The paper's studies with this project's improvements switched on (the code's defaults), for
# comparison with paper_all.yaml, which runs the paper's method (docs/method.md, "The paper's
# settings"). Each study's results go to results/<name>_ours/; `report` shows them beside the
# paper's method in reproduction.csv.
#   python -m emato_sumo scenarios/paper_ours.yaml --jobs 2
studies:
  - file: png_900m.yaml
    set: [name=png_900m_ours, png.include_cruise_duration=true]
  - file: ablation_hwfet.yaml
    set: [name=ablation_hwfet_ours, acc.opening_decel_mps2=0.5, acc.elastic_end=true]
  - file: acc_combined.yaml
    set: [name=acc_combined_ours, acc.opening_decel_mps2=0.5, acc.elastic_end=true]
  - file: paper_frenet.yaml
    set: [name=paper_frenet_ours, reference.unchecked_retiming=false]
