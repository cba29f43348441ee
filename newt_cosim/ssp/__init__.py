"""The Newt SSP system: its sources generated from the FMU declarations and the physics
(:mod:`.generate`, ``python -m newt_cosim.ssp.generate``), the physics parameters as component
variables and back (:mod:`.physics_params`), the archives packed (:mod:`.pack`), and
``newt-cosim build`` (= ``python build_fmus.py``): both FMU sets, then the SSPs (:mod:`.build`)."""
