"""RoadProfile FMU: ground height y_g(x) under the front tyre (thesis sec. 5.6.2, eq. 5.66).

Maps FMI variables onto ``newt_physics.road.make_profile``; no equation lives here. Algebraic:
the outputs are functions of the input position ``x`` only.
"""

from __future__ import annotations

from newt_fmu_base import POSITIVE, NewtFmuBase, inp, out, param
from newt_physics import road


class RoadProfile(NewtFmuBase):
    """Road height and slope at the vehicle's position; kind chosen by a String parameter."""

    DESCRIPTION = ("Newt road profile y_g(x) (Lange 2015, sec. 5.6.2): flat, bump, pothole, "
                   "washboard, sine_sweep, iso8608 (random road) or a CSV table, optional "
                   "rigid-wheel envelope")
    DEFAULT_STEP = 1e-3
    DEFAULT_STOP = 10.0
    MODEL_EXCHANGE = True
    VARIABLES = [
        param("kind", "flat",
              description="flat, bump, pothole, washboard, sine_sweep, iso8608 or table",
              type="String"),
        param("x_start", 0.0, "m", "start of the road feature"),
        param("length", 0.5, "m",
              "length of the feature (bump, pothole, washboard, sweep, iso8608)", min=POSITIVE),
        param("depth", 0.05, "m", "pothole depth, positive down"),
        param("height", 0.05, "m", "bump height, positive up"),
        param("amplitude", 0.01, "m", "washboard amplitude; sine sweep amplitude at the start"),
        param("wavelength", 0.5, "m", "washboard wavelength; sine sweep start wavelength",
              min=POSITIVE),
        param("wavelength_end", 0.1, "m", "sine sweep end wavelength (<= wavelength)",
              min=POSITIVE),
        param("amplitude_ratio", 1.0, "1", "sine sweep amplitude at the end / at the start "
              "(ADAMS amplitude_at_end / amplitude_at_start; 1 = constant)", min=0.0),
        param("sweep_type", 0, description="sine sweep as ADAMS sweep_type: 0 = linear (spatial "
              "frequency linear in travel), 1 = logarithmic (wavelength falls by a constant "
              "factor per cycle)", min=0, max=1, type="Integer"),
        param("iso_class", "C", description="ISO 8608 road class A-H", type="String"),
        param("seed", 0, description="random seed of the iso8608 road", type="Integer"),
        param("table_file", "", description="CSV with columns x,y_g (m): path, or name in the FMU "
              "resources", type="String"),
        param("envelope_radius", 0.0, "m", "rigid wheel envelope radius (0 = point contact)",
              min=0.0),
        inp("x", 0.0, "m", "longitudinal position of the tyre contact point",
            nominal=100.0),  # as RigidLongitudinal.x
        out("y_g", "m", "ground height, positive up (eq. 5.66)", depends=("x",)),
        out("slope", "1", "road slope dy_g/dx", depends=("x",)),
    ]
    EQUATIONS = [
        ("eq. 5.66", "y_g = y_g(x)"),
        ("bump",
         "y_g = height/2 (1 - cos(2 pi (x - x_start)/length)) on [x_start, x_start + length]"),
        ("pothole", "y_g = -depth on [x_start, x_start + length)"),
        ("washboard", "y_g = amplitude sin(2 pi (x - x_start)/wavelength), whole wavelengths"),
        ("sine_sweep (Fig. 5.13, sec. 7.2; ADAMS/COSIN 2D road sine_sweep)",
         "y_g = A(s) sin(phase(s)), s = x - x_start, A linear amplitude -> "
         "amplitude amplitude_ratio"),
        ("sine_sweep, sweep_type 0",
         "spatial frequency linear in s: 1/wavelength -> 1/wavelength_end"),
        ("sine_sweep, sweep_type 1",
         "local wavelength linear in s (wavelength -> wavelength_end): a constant ratio "
         "per cycle"),
        ("iso8608", "random phases, PSD Gd(n0) (n/n0)^-2 of the class, reproducible by seed"),
        ("envelope_radius > 0", "height of a rigid circle rolling over the profile"),
    ]
    CONVENTIONS = [
        "x forward (RigidLongitudinal.x), y_g positive up from the static level.",
        "Pothole depth positive down.",
    ]

    def _build(self):
        kind = str(self.kind).strip().lower()
        names = road.profile_parameters(kind)  # raises ParameterError for an unknown kind
        params = {n: getattr(self, n) for n in names}
        if "table_file" in params:
            params["table_file"] = self.resolve_resource(str(self.table_file))
        self._profile = road.make_profile(kind, **params)

    def _initial_state(self):
        self._state = ()  # algebraic: no state

    def _advance(self, t, h):
        pass

    def _evaluate(self):
        values = self.y_g, self.slope = self._profile.height_and_slope(float(self.x))
        return values
