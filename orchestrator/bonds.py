"""Power bonds: the energy residual of a force/velocity connection pair (as libcosim's ECCO).

A bond ``A.F:B.v`` pairs the force output ``F`` of component A with the velocity output ``v`` of
component B, where B receives F (``B.F_in <- A.F``) and A receives v (``A.v_in <- B.v``). Over a
macro step A delivers ``F * v_in`` and B receives ``F_in * v``; with the inputs held and the
outputs averaged over the step (trapezoid) their difference is the *power residual*
``dP = F v_in - F_in v`` (the inputs taken back to their sources' units), zero for a perfect
(monolithic) coupling. Its integral over time is the *energy residual* ``dE``: energy created
(> 0) or destroyed by the coupling (Sadjina et al. 2019, the quantity ECCO controls).
Declared with ``--power-bond A.F:B.v`` or an SSD annotation
``<ssc:Annotation type="org.orchestrator.powerBonds"><PowerBond force="A.F"
velocity="B.v"/></ssc:Annotation>`` on the system.
"""


from .errors import ParameterError, SSPError

ANNOTATION_TYPE = "org.orchestrator.powerBonds"
_NS_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"


def ssd_bonds(ssd):
    """``['A.F:B.v', ...]`` from the SSD's powerBonds annotations (anywhere in the file)."""
    root = ssd.annotation_root()
    out = []
    for ann in root.iter(f"{{{_NS_SSC}}}Annotation"):
        if ann.get("type") != ANNOTATION_TYPE:
            continue
        for b in ann:
            if b.tag.rpartition("}")[2] == "PowerBond":
                if not b.get("force") or not b.get("velocity"):
                    raise SSPError("PowerBond needs force=\"C.F\" and velocity=\"C.v\"",
                                   file=ssd.path, element=f"Annotation '{ANNOTATION_TYPE}'")
                out.append(f"{b.get('force')}:{b.get('velocity')}")
    return out


def _output_index(system, name, ypos, what, spec):
    comp, _, var = name.partition(".")
    try:
        c = system.component(comp)
    except Exception:
        c = None
    if c is None or var not in c.variables or c.variables[var].causality != "output":
        raise ParameterError(f"--power-bond {spec}: {what} '{name}' is not an output of a "
                             "component", variable=name)
    return c.index, ypos[(c.index, var)]


def resolve_bonds(system, specs, links, ypos):
    """``[(label, iF, iv, link of v_in, link of F_in, (gains, offsets))]`` (indices into the
    outputs and the links)."""
    out = []
    for spec in specs:
        force, sep, vel = str(spec).partition(":")
        if not sep or not force or not vel:
            raise ParameterError(f"--power-bond {spec!r} must be A.F:B.v (force output, "
                                 "velocity output)")
        cf, iF = _output_index(system, force.strip(), ypos, "force", spec)
        cv, iv = _output_index(system, vel.strip(), ypos, "velocity", spec)
        f_var, v_var = force.strip().partition(".")[2], vel.strip().partition(".")[2]
        l_vin = [i for i, lk in enumerate(links)
                 if lk.src == cv and lk.src_var.name == v_var and lk.dst == cf]
        l_fin = [i for i, lk in enumerate(links)
                 if lk.src == cf and lk.src_var.name == f_var and lk.dst == cv]
        if not l_vin or not l_fin:
            raise ParameterError(f"--power-bond {spec}: needs connections {vel.strip()} -> "
                                 f"{force.strip().partition('.')[0]} and {force.strip()} -> "
                                 f"{vel.strip().partition('.')[0]}")
        lv, lf = links[l_vin[0]], links[l_fin[0]]
        out.append((f"{force.strip()}:{vel.strip()}", iF, iv, l_vin[0], l_fin[0],
                    (lv.gain, lv.offset, lf.gain, lf.offset)))
    return out


class PowerBonds:
    """Accumulates the power and energy residual of each bond over accepted steps."""

    def __init__(self, bonds):
        self.bonds = bonds
        self.energy = [0.0] * len(bonds)
        self.abs_energy = [0.0] * len(bonds)
        self.peak_power = [0.0] * len(bonds)
        self.transferred = [0.0] * len(bonds)

    def add(self, y_old, y_new, u, H):
        """One step: outputs at both ends, held inputs ``u`` (link order), length H."""
        for b, (_, iF, iv, l_vin, l_fin, (gv, ov, gf, of)) in enumerate(self.bonds):
            F = 0.5 * (y_old[iF] + y_new[iF])
            v = 0.5 * (y_old[iv] + y_new[iv])
            # inputs back in their sources' units: the residual is in F's unit times v's
            p_a, p_b = F * (u[l_vin] - ov) / gv, (u[l_fin] - of) / gf * v
            dp = p_a - p_b
            self.energy[b] += dp * H
            self.abs_energy[b] += abs(dp) * H
            self.transferred[b] += abs(p_a) * H
            self.peak_power[b] = max(self.peak_power[b], abs(dp))

    def report(self):
        return {label: {"energy_residual_J": self.energy[b],
                        "abs_energy_residual_J": self.abs_energy[b],
                        "energy_transferred_J": self.transferred[b],
                        "peak_power_residual_W": self.peak_power[b]}
                for b, (label, *_) in enumerate(self.bonds)}
