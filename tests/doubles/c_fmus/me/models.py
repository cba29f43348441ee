"""The Model Exchange test doubles, each declared once: its variables here, its equations in
``<model>.c``. :func:`model_description` writes the FMI 2.0 or 3.0 modelDescription.xml and
:func:`c_header` the C declarations (value references, start values, states) the model and
both FMI layers (``fmi2_me.c``, ``fmi3_me.c``) compile against, as the Modelica Reference FMUs
share one model source between their FMI layers.

Value reference 0 is ``time``; the others number the variables in their order here. Every
value lives in the instance's ``r`` (Real/Float64) or ``i`` (Integer/Int32/Boolean) array at
the index of its value reference.
"""

from __future__ import annotations

import dataclasses
from xml.sax.saxutils import quoteattr

UNITS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "s": {"s": 1},
         "1/s": {"s": -1}, "1": {}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1},
         "rad/s2": {"rad": 1, "s": -2}, "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2},
         "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
         "N.m.s": {"kg": 1, "m": 2, "s": -1}}


@dataclasses.dataclass
class Var:
    name: str
    causality: str            # parameter, input, output, local
    type: str                 # Real, Integer, Boolean
    start: float | int | None = None
    unit: str | None = None
    description: str = ""
    variability: str | None = None   # default: continuous (Real), discrete (others)
    derivative: str | None = None    # this variable is der(<state>)
    depends: tuple | None = None     # outputs: the inputs it depends on directly
    initial: str | None = None       # default: exact with a start value, else calculated

    @property
    def var_variability(self):
        if self.variability:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"


@dataclasses.dataclass
class Model:
    name: str
    guid: str
    description: str
    variables: list
    indicators: tuple = ()       # variables whose sign changes are the state events
    stop_time: float = 3.0
    source: str = ""             # <source>.c holds the equations


def _gyro():
    """The GyroStabilizer double's variables (names, units and start values of
    ../gyro_double/modelDescription.xml) with its four states and their derivatives."""
    def state(name, unit, der_unit, description):
        # approx: the model sets the state at the end of initialisation (phi0, rest)
        return [Var(name, "output", "Real", 0.0, unit, description, initial="approx"),
                Var(f"der({name})", "local", "Real", None, der_unit, f"derivative of {name}",
                    derivative=name)]

    def par(name, start, unit, description, variability=None):
        return Var(name, "parameter", "Real", start, unit, description, variability=variability)

    def out(name, unit, description):
        return Var(name, "output", "Real", None, unit, description)

    inputs = [Var("v", "input", "Real", 0.0, "m/s", "vehicle forward speed"),
              Var("a", "input", "Real", 0.0, "m/s2", "longitudinal acceleration"),
              Var("y_v", "input", "Real", 0.0, "m", "front sprung displacement, up"),
              Var("z_v", "input", "Real", 0.0, "m/s", "front sprung velocity, up"),
              Var("M_dist", "input", "Real", 0.0, "N.m", "disturbance roll moment about +x"),
              Var("F_lat", "input", "Real", 0.0, "N",
                  "lateral disturbance force at CoG height, +y"),
              Var("enable", "input", "Boolean", True, None, "balancing controller on")]
    states = (state("phi", "rad", "rad/s", "roll angle, + = leaning right")
              + state("phi_dot", "rad/s", "rad/s2", "roll rate")
              + state("delta", "rad", "rad/s", "gimbal angle")
              + state("delta_dot", "rad/s", "rad/s2", "gimbal rate"))
    outputs = [out("M_roll", "N.m", "precession moment on the body about +x"),
               out("T_gimbal", "N.m", "gimbal motor torque"),
               out("M_pitch", "N.m", "gyro reaction on the body about +y"),
               out("M_yaw", "N.m", "gyro reaction on the body about +z"),
               out("dN_f_gyro", "N", "front load change M_pitch/b"),
               Var("mode", "output", "Integer", None, None, "0 = disabled, 1 = balancing",
                   depends=("enable",))]
    params = [par("m", 316.5, "kg", "vehicle mass"),
              par("g", 9.81, "m/s2", "gravitational acceleration"),
              par("h_g", 0.56, "m", "CoG height at the static ride height"),
              par("b", 2.5, "m", "wheelbase"),
              par("x_g", 1.409, "m", "CoG distance behind the front axle"),
              par("I_x", 163.34565, "kg.m2", "roll inertia about the ground contact line"),
              par("H", 188.49556, "N.m.s", "flywheel angular momentum"),
              par("I_g", 0.25, "kg.m2",
                  "inertia of flywheel + gimbal frame about the gimbal axis"),
              par("omega_srv", 50.0, "rad/s", "gimbal rate servo bandwidth"),
              par("K_p", 4809.6226, "N.m", "roll angle gain", "tunable"),
              par("K_d", 1119.1734, "N.m.s", "roll rate gain", "tunable"),
              par("K_c", 0.75156547, "1/s", "gimbal centring gain", "tunable"),
              par("phi0", 0.0, "rad", "initial roll angle")]
    return inputs + states + outputs + params


MODELS = {m.name: m for m in [
    Model("MEBouncingBall", "{6b1f0a52-3c11-4f0e-9d2e-1b9a6c0e7a01}",
          "ball dropped from h0 = 1 m bouncing on the ground (state event h = 0, restitution e; "
          "it stops below v_min)",
          [Var("h", "output", "Real", 1.0, "m", "height of the ball above the ground"),
           Var("der(h)", "local", "Real", None, "m/s", "derivative of h", derivative="h"),
           Var("v", "output", "Real", 0.0, "m/s", "vertical velocity of the ball, up positive"),
           Var("der(v)", "local", "Real", None, "m/s2", "derivative of v", derivative="v"),
           Var("g", "parameter", "Real", -9.81, "m/s2", "gravitational acceleration, up positive"),
           Var("e", "parameter", "Real", 0.7, "1", "coefficient of restitution"),
           Var("v_min", "parameter", "Real", 0.1, "m/s",
               "rebound speed below which the ball rests"),
           Var("bounces", "output", "Integer", 0, None, "number of bounces so far", depends=()),
           Var("resting", "output", "Boolean", False, None, "the ball has come to rest",
               depends=())],
          indicators=("h",), stop_time=3.0, source="bouncing_ball"),
    Model("MEStiffLinear", "{6b1f0a52-3c11-4f0e-9d2e-1b9a6c0e7a02}",
          "stiff linear system x1' = k (x2 - x1), x2' = (u - x2) / T (eigenvalues -k, -1/T)",
          [Var("u", "input", "Real", 1.0, "m", "input driving x2"),
           Var("x1", "output", "Real", 1.0, "m", "fast state, follows x2 with rate k"),
           Var("der(x1)", "local", "Real", None, "m/s", "derivative of x1", derivative="x1"),
           Var("x2", "output", "Real", 0.0, "m", "slow state, first-order lag of u"),
           Var("der(x2)", "local", "Real", None, "m/s", "derivative of x2", derivative="x2"),
           Var("k", "parameter", "Real", 1000.0, "1/s", "rate of the fast mode"),
           Var("T", "parameter", "Real", 1.0, "s", "time constant of the slow mode")],
          stop_time=3.0, source="stiff_linear"),
    Model("MEStair", "{6b1f0a52-3c11-4f0e-9d2e-1b9a6c0e7a03}",
          "stair: counter + 1 at every time event t = period, 2 period, ...; asks to end the "
          "simulation when the counter reaches n_stop (0: never)",
          [Var("counter", "output", "Integer", 0, None, "number of time events so far",
               depends=()),
           Var("y", "output", "Real", 0.0, "m", "counter times the step height", depends=(),
               variability="discrete"),
           Var("height", "parameter", "Real", 0.5, "m", "height of one stair step"),
           Var("period", "parameter", "Real", 1.0, "s", "time between two stair steps"),
           Var("n_stop", "parameter", "Integer", 0, None,
               "counter value at which the FMU asks to end the simulation (0: never)")],
          stop_time=5.0, source="stair"),
    Model("MEFeedthrough", "{6b1f0a52-3c11-4f0e-9d2e-1b9a6c0e7a04}",
          "direct feedthrough: y = gain u, n_out = n_in, b_out = b_in (no states); positive = "
          "u > 0, a discrete state updated at the event of u crossing zero",
          [Var("u", "input", "Real", 0.0, "m", "Real input"),
           Var("y", "output", "Real", None, "m", "gain times u", depends=("u",)),
           Var("gain", "parameter", "Real", 2.0, "1", "gain from u to y"),
           Var("n_in", "input", "Integer", 0, None, "Integer input"),
           Var("n_out", "output", "Integer", None, None, "equals n_in", depends=("n_in",)),
           Var("b_in", "input", "Boolean", False, None, "Boolean input"),
           Var("b_out", "output", "Boolean", None, None, "equals b_in", depends=("b_in",)),
           Var("positive", "output", "Boolean", False, None,
               "u > 0, updated only at events (u crossing zero)", depends=("u",))],
          indicators=("u",), stop_time=1.0, source="feedthrough"),
    Model("MEGyroStabilizer", "{6b1f0a52-3c11-4f0e-9d2e-1b9a6c0e7a05}",
          "the GyroStabilizer double's roll/CMG equations (../gyro_double/gyro_model.inc) as a "
          "Model Exchange model: the importer integrates phi, phi_dot, delta, delta_dot",
          _gyro(), stop_time=10.0, source="gyro"),
]}


def _vr(model):
    return {v.name: i + 1 for i, v in enumerate(model.variables)}


def _c_name(name):
    return "".join(ch if ch.isalnum() else "_" for ch in name).strip("_")


def _initial(v):
    if v.causality in ("parameter",) or v.causality == "input":
        return None
    if v.initial:
        return v.initial
    if v.derivative or v.start is None:
        return "calculated"
    return "exact"


def _fmt(v, x):
    if v.type == "Boolean":
        return "true" if x else "false"
    return repr(float(x)) if v.type == "Real" else str(int(x))


def model_description(model: Model, fmi: str) -> str:
    """The modelDescription.xml of ``model`` for FMI ``fmi`` ('2.0' or '3.0')."""
    vr = _vr(model)
    fmi3 = fmi == "3.0"
    head = (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="{fmi}" '
            f'modelName="{model.name}" description={quoteattr(model.description)} '
            'generationTool="tests/doubles/c_fmus/me/models.py" variableNamingConvention='
            '"structured" ' + (f'instantiationToken="{model.guid}">' if fmi3 else
                               f'guid="{model.guid}" numberOfEventIndicators='
                               f'"{len(model.indicators)}">'))
    me = (f'<ModelExchange modelIdentifier="{model.name}" canGetAndSetFMUState="true" '
          'needsCompletedIntegratorStep="false"/>' if fmi3 else
          f'<ModelExchange modelIdentifier="{model.name}" canGetAndSetFMUstate="true" '
          'completedIntegratorStepNotNeeded="true" canNotUseMemoryManagementFunctions="true"/>')
    used = sorted({v.unit for v in model.variables if v.unit} | {"s"})   # s: time
    def base(u):
        return " ".join(f"{k}={quoteattr(str(e))}" for k, e in UNITS[u].items())

    units = ("<UnitDefinitions>" + "".join(f'<Unit name="{u}"><BaseUnit {base(u)}/></Unit>'
                                           for u in used) + "</UnitDefinitions>")
    de = f'<DefaultExperiment startTime="0" stopTime="{model.stop_time}"/>'
    index = {v.name: i + 2 for i, v in enumerate(model.variables)}   # FMI 2.0: time is 1
    rows = []
    t3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    for v in [Var("time", "independent", "Real", None, "s", "simulation time")] + model.variables:
        ref = 0 if v.name == "time" else vr[v.name]
        attrs = (f'name={quoteattr(v.name)} valueReference="{ref}" causality="{v.causality}" '
                 f'variability="{"continuous" if v.name == "time" else v.var_variability}"')
        ini = None if v.name == "time" else _initial(v)
        if ini:
            attrs += f' initial="{ini}"'
        attrs += f" description={quoteattr(v.description)}"
        extra = ""
        if v.start is not None:
            extra += f' start="{_fmt(v, v.start)}"'
        if v.unit:
            extra += f' unit="{v.unit}"'
        if v.derivative:
            extra += f' derivative="{(vr if fmi3 else index)[v.derivative]}"'
        if fmi3:
            rows.append(f"<{t3[v.type]} {attrs}{extra}/>")
        else:
            rows.append(f"<ScalarVariable {attrs}><{v.type}{extra}/></ScalarVariable>")
    outputs = [v for v in model.variables if v.causality == "output"]
    ders = [v for v in model.variables if v.derivative]
    init = [v for v in outputs if _initial(v) in ("approx", "calculated")] + ders

    state_names = {v.derivative for v in ders}

    def deps(v, ref):
        if v.depends is not None:
            return ' dependencies="' + " ".join(str(ref[d]) for d in v.depends) + '"'
        return ' dependencies=""' if v.name in state_names else ""

    if fmi3:
        ms = ("".join(f'<Output valueReference="{vr[v.name]}"{deps(v, vr)}/>' for v in outputs)
              + "".join(f'<ContinuousStateDerivative valueReference="{vr[v.name]}"/>'
                        for v in ders)
              + "".join(f'<InitialUnknown valueReference="{vr[v.name]}"/>' for v in init)
              + "".join(f'<EventIndicator valueReference="{vr[n]}"/>' for n in model.indicators))
    else:
        ms = (("<Outputs>" + "".join(f'<Unknown index="{index[v.name]}"{deps(v, index)}/>'
                                      for v in outputs) + "</Outputs>" if outputs else "")
              + ("<Derivatives>" + "".join(f'<Unknown index="{index[v.name]}"/>' for v in ders)
                 + "</Derivatives>" if ders else "")
              + ("<InitialUnknowns>" + "".join(f'<Unknown index="{index[v.name]}"/>'
                                                for v in init) + "</InitialUnknowns>"
                 if init else ""))
    return (head + me + units + de + "<ModelVariables>" + "".join(rows) + "</ModelVariables>"
            + f"<ModelStructure>{ms}</ModelStructure></fmiModelDescription>\n")


def c_header(model: Model) -> str:
    """``model_vars.h``: value references, types, start values, states and sizes."""
    vr = _vr(model)
    n = len(model.variables) + 1
    states = [v for v in model.variables if v.derivative]
    out = [f"/* generated by tests/doubles/c_fmus/me/models.py from the {model.name} "
           "declaration: do not edit */",
           "#ifndef MODEL_VARS_H", "#define MODEL_VARS_H",
           f'#define MODEL_NAME "{model.name}"', f'#define MODEL_GUID "{model.guid}"',
           f"#define NV {n}", f"#define NX {len(states)}", f"#define NZ {len(model.indicators)}",
           "enum { vr_time = 0, " + ", ".join(f"vr_{_c_name(v.name)} = {vr[v.name]}"
                                              for v in model.variables) + " };",
           "/* 'R' Real, 'I' Integer, 'B' Boolean per value reference; 'T' time */",
           'static const char VAR_TYPE[NV + 1] = "T' + "".join(v.type[0] for v in model.variables)
           + '";',
           "/* settable in: 'p' parameter (before and in initialisation), 'i' input (always), "
           "'x' state (initial), '-' never */",
           'static const char VAR_SET[NV + 1] = "-' + "".join(
               "p" if v.causality == "parameter" else "i" if v.causality == "input" else
               "x" if any(s.derivative == v.name for s in model.variables) else "-"
               for v in model.variables) + '";',
           "static const double START[NV] = {0.0, " + ", ".join(
               _fmt(v, v.start if v.start is not None else 0).replace("true", "1").replace(
                   "false", "0") for v in model.variables) + "};"]
    if states:
        out.append("static const unsigned STATE_VR[NX] = {" + ", ".join(
            f"vr_{_c_name(s.derivative)}" for s in states) + "};")
        out.append("static const unsigned DER_VR[NX] = {" + ", ".join(
            f"vr_{_c_name(s.name)}" for s in states) + "};")
    else:
        out.append("static const unsigned STATE_VR[1] = {0};")
        out.append("static const unsigned DER_VR[1] = {0};")
    out.append("#endif")
    return "\n".join(out) + "\n"
