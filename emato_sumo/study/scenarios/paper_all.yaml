# The whole paper in one command: five scenario files in one process pool (77 runs, resumable).
#   python -m emato_sumo paper_all --jobs 2
#   python -m emato_sumo report results
# Each entry's results go to results/<its name>/; `report` rebuilds the tables and figures.
studies:
  - png_900m.yaml          # pulse and glide: CC, Quintic-E, EMATO (3 runs; Fig. 3, PnG table)
  - ablation_hwfet.yaml    # Table IV: four weight sets x three slopes (12 runs)
  - acc_combined.yaml      # Table III, Fig. 4C, Fig. 6A-C: 2 vehicles x 3 slopes x 4 algorithms, all 7 cycles (24 runs)
  - paper_frenet.yaml      # Table V, Fig. 6D-F: 2 vehicles x 3 slopes x 6 algorithms (36 runs)
  - file: frenet_3lane.yaml  # the x-y figure of the highway with its traffic (2 runs recording the traffic)
    set: [output.traffic=true]
