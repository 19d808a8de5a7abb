# Light-duty 7-speed truck of the EMATO paper (reference param/param.py, TruckParam):
# M = 4800 kg, A = 2.5 m^2, Cd = 0.6, mu = 0.006, air density 1.184 kg/m^3; the fuel
# polynomial is the authors' fit to a TruckSim engine map through an ECO gear policy.
# The file format (every field, its unit, what is optional): docs/vehicles.md.
name: truck
description: EMATO paper light-duty truck (TruckSim map fit)
physical:
  mass_kg: 4800.0
  frontal_area_m2: 2.5
  drag_coefficient: 0.6
  rolling_coefficient: 0.006
  air_density_kgpm3: 1.184
  gravity_mps2: 9.81
resistance:
  k1_per_m: 0.000185
  k2_mps2: 0.05886
  k3_mps2: 9.81
fuel:
  o: [0.335052784, 0.00909017093, 3.75745106e-08, 3.49357492e-08, 6.97402869e-08]
  c: [0.165498859, 0.360700787, 0.000242297665]
  idle_mlps: 0.058
  braking: idle_clamp   # the paper's accounting while braking (decision 2)
limits:
  v_mps: [0.0, 27.0]
  a_traction_mps2: [0.0, 3.0]
  a_brake_mps2: [0.0, 5.0]
  a_mps2: [-3.0, 2.0]
  jerk_max_mps3: 5.0
sumo:
  emission_class: HBEFA4/RT_le7.5t_Euro-VI_A-C
  fuel: diesel
  fuel_density_gpl: 835.0
  length_m: 7.5
  width_m: 2.4
