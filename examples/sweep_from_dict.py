"""A scenario built in Python: cruise control against EMATO pulse-and-glide over 300 m, for both vehicles (README, "Python API")."""
import emato_sumo

summary, path = emato_sumo.run_scenario({"name": "png_300m", "kind": "png", "stop": {"distance_m": 300},
                                         "sweep": {"vehicle": ["sedan", "truck"], "algorithm": ["CC", "EMATO"]}})
print(summary.pivot_table(index="vehicle", columns="algorithm", values=["fuel_ml", "sumo_fuel_ml"]))
