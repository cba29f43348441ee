"""Newt front-end physics: the thesis's parametric models (Lange, KTH 2015), once.

Pure numpy/scipy. Only relative imports inside this package: ``build_fmus.py`` copies it into
every FMU under a unique package name, so it must not refer to itself as ``newt_physics``.

Modules
-------
parameters   parameter tables as data (Tables 4.1, 4.2, 5.1, 5.4, 5.7, 5.8, 5.10, 6.1)
units        SI unit table (BaseUnit exponents, nominals), shared with the FMUs and the SSD
errors       ParameterError, GeometryError and the messages of the physics' checks
longitudinal rigid longitudinal vehicle model, inverse and forward (sec. 5.1)
braking      ideal braking (sec. 5.4)
kinematics   front four-bar linkage (sec. 5.2)
antidive     instant centre, xi_F, ADR, load-transfer split (sec. 5.3)
optimisation geometry optimisation (sec. 5.5)
quarter_car  transient quarter car (sec. 5.6)
half_vehicle pitch-plane half vehicle with the rear swing arm (sec. 6.1, Table 6.1)
gyro         roll pendulum with a control-moment gyroscope (the gyro slot's stand-in)
road         road profiles y_g(x) (road_base, road_shapes, road_grid: their parts)
manoeuvre    torque profiles, the thesis straight-line manoeuvre
csv_columns  the one reader of the numeric CSV tables (road table, torque table)
"""

__version__ = "0.1.0"
