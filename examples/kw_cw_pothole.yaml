# Quarter-car tuning on the pothole, as a YAML study spec (same tables and keys as TOML).
#
# Thesis sec. 5.6 / Table 5.10: k_w = 25 kN/m and c_w = 1.5 kN.s/m give f_n = 2.04 Hz and
# zeta = 0.40. Which pair keeps the body frequency near 1.5 Hz (1.4-1.9 Hz) with the least
# wheel travel over the 50 mm pothole at 100 kph? A 4 x 3 grid, heat maps in
# plots/heatmap.png, the answer in selection.json (and printed).
#
#   newt-cosim sweep examples/kw_cw_pothole.yaml --out runs/kw-cw-pothole

study:
  name: "k_w x c_w: pothole tyre load, wheel travel, f_n"
  application: newt
  parameter_set: baseline
  scenario: pothole                 # 1 s before to 1.5 s after the pothole, at 100 kph
  kpis: [peak_tyre_load_pothole, min_tyre_load_pothole, wheel_travel_range, f_n, zeta]

simulation:
  step: 0.001                       # s; the pothole's edges need the fine step

parameters:
  vehicle.k_w: {start: 15e3, stop: 30e3, num: 4}     # N/m (YAML 1.2 floats: 15e3 is 15000.0)
  vehicle.c_w: [1000.0, 1500.0, 2000.0]              # N.s/m

sampling:
  method: grid

select:                             # the best run of the table, after the sweep
  minimize: wheel_travel_range
  where: ["f_n >= 1.4", "f_n <= 1.9"]
