# Sedan of the EMATO paper (reference implementation param/param.py, CarParam).
# Resistance from the literature sedan model (Kamal et al.); the fuel polynomial is that
# model re-expressed in traction acceleration (o, c); see docs/method.md section 2.3.
# The file format (every field, its unit, what is optional): docs/vehicles.md.
name: sedan
description: EMATO paper sedan (literature model remapped to traction acceleration)
# physical: not given. The literature model states only k1 and k2 (mu = k2 / g = 0.015), not
# the mass, frontal area and drag coefficient behind k1; `physical` is optional where they are
# unknown (the truck and every file `fit` writes have it).
resistance:
  k1_per_m: 0.0003946666666666667
  k2_mps2: 0.14715
  k3_mps2: 9.81
fuel:
  o: [0.146269884, 0.0102544085, -0.00092819697, 2.154232e-05, -4.242666666666667e-07]
  c: [0.07224, 0.09681, 0.001075]
  idle_mlps: 0.052
  braking: idle_clamp   # the paper's accounting while braking (decision 2)
limits:
  v_mps: [0.0, 27.0]
  a_traction_mps2: [0.0, 3.0]
  a_brake_mps2: [0.0, 5.0]
  a_mps2: [-3.0, 2.0]
  jerk_max_mps3: 10.0
sumo:
  emission_class: HBEFA4/PC_petrol_Euro-4
  fuel: petrol
  fuel_density_gpl: 745.0
  length_m: 4.5
  width_m: 1.8
