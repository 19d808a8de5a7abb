"""Run the ACC case study for 30 s, print its summary, plot speed and cumulative fuel (docs/usage.md, "Python API")."""
import matplotlib.pyplot as plt
import pandas as pd

import emato_sumo

results = emato_sumo.run_scenario("acc_hwfet", overrides={"stop.time_s": 30})  # a shipped scenario, by name
print(results.summary[["algorithm", "distance_m", "fuel_ml", "sumo_fuel_ml", "mpg"]])
ts = pd.read_csv(results.run_dir() / "timeseries.csv")
ego = ts[ts.role == "ego"]
fig, (speed, fuel) = plt.subplots(2, sharex=True)
speed.plot(ego.time_s, ego.v_mps), speed.set_ylabel("speed [m/s]")
fuel.plot(ego.time_s, ego.fuel_ml), fuel.set_ylabel("fuel used [mL]"), fuel.set_xlabel("time [s]")
fig.savefig("acc_hwfet.png")
