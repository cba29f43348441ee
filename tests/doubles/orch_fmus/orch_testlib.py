"""Shared helpers for the orchestrator tests: build the test FMUs once, write SSDs."""
import shutil
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import pytest

HERE = Path(__file__).parent
SCRIPTS = ("orchtest_oscillator", "orchtest_gain", "orchtest_fault")
CLASSES = {"orchtest_oscillator": "OrchtestOscillator", "orchtest_gain": "OrchtestGain",
           "orchtest_fault": "OrchtestFault"}
_BUILT = {}


def build_fmus(dest):
    """Build the test FMUs into dest (once per process); returns {script: fmu path}."""
    if _BUILT:
        return dict(_BUILT)
    from pythonfmu import FmuBuilder
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    for s in SCRIPTS:
        _BUILT[s] = Path(FmuBuilder.build_FMU(HERE / f"{s}.py", dest=dest,
                                              project_files=[HERE / "orchtest_xml.py"]))
    return dict(_BUILT)


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    from shared_build import shared_build
    return shared_build(tmp_path_factory, "orch_fmus", build_fmus)


def connector(name, kind, typ="Real", unit=None):
    u = f" unit={quoteattr(unit)}" if unit else ""
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:{typ}{u}/></ssd:Connector>'


def write_ssp(folder, components, connections, units=None, bindings="", default=None,
              fmus=None, extra_files=None, archive=True, name="TestSystem"):
    """Write an SSP folder (and .ssp zip) from compact descriptions.

    components: list of (name, fmu_key, [connector xml...], binding_xml)
    connections: list of (start_elem, start_conn, end_elem, end_conn[, transformation_xml])
    """
    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    comp_xml = []
    used = set()
    for cname, key, cons, binding in components:
        src = f"resources/{Path(fmus[key]).name}" if key in fmus else key
        if key in fmus and key not in used:
            shutil.copy(fmus[key], folder / "resources" / Path(fmus[key]).name)
            used.add(key)
        comp_xml.append(f'<ssd:Component name="{cname}" source="{src}" '
                        'type="application/x-fmu-sharedlibrary"><ssd:Connectors>'
                        + "".join(cons) + "</ssd:Connectors>" + (binding or "")
                        + "</ssd:Component>")
    conn_xml = []
    for c in connections:
        inner = c[4] if len(c) > 4 else ""
        conn_xml.append(f'<ssd:Connection startElement="{c[0]}" startConnector="{c[1]}" '
                        f'endElement="{c[2]}" endConnector="{c[3]}">{inner}</ssd:Connection>')
    units_xml = ""
    if units:
        units_xml = "<ssd:Units>" + "".join(
            f'<ssc:Unit name="{n}"><ssc:BaseUnit {attrs}/></ssc:Unit>'
            for n, attrs in units.items()) + "</ssd:Units>"
    de = ""
    if default:
        de = f'<ssd:DefaultExperiment startTime="{default[0]}" stopTime="{default[1]}"/>'
    ssd = ('<?xml version="1.0" encoding="UTF-8"?>\n'
           '<ssd:SystemStructureDescription '
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
           'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
           'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
           f'version="1.0" name="{name}">'
           f'<ssd:System name="{name}">{bindings}<ssd:Elements>{"".join(comp_xml)}'
           f'</ssd:Elements><ssd:Connections>{"".join(conn_xml)}</ssd:Connections></ssd:System>'
           f'{units_xml}{de}</ssd:SystemStructureDescription>\n')
    (folder / "SystemStructure.ssd").write_text(ssd, encoding="utf-8")
    for rel, text in (extra_files or {}).items():
        p = folder / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    if not archive:
        return folder
    ssp = folder.with_suffix(".ssp")
    with zipfile.ZipFile(ssp, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(folder).as_posix())
    return ssp


def binding(source):
    return (f'<ssd:ParameterBindings><ssd:ParameterBinding source="{source}"/>'
            '</ssd:ParameterBindings>')


OSC_CONNECTORS = [connector("x_p", "input", unit="m"), connector("v_p", "input", unit="m/s"),
                  connector("F_ext", "input", unit="N"), connector("x", "output", unit="m"),
                  connector("v", "output", unit="m/s"), connector("F_c", "output", unit="N")]


def oscillator_ssp(folder, fmus, mode="force", params=None):
    """Two-mass oscillator split into two FMUs.

    mode 'force': A gets the coupling force F_c from B (B has direct feedthrough);
    mode 'displacement': each mass gets the other's x, v and computes the coupling itself.
    """
    p = {"A.m": 1.0, "A.k": 4.0, "A.c": 0.1, "A.x0": 1.0,
         "B.m": 2.0, "B.k": 1.0, "B.c": 0.2, "B.k_c": 3.0, "B.c_c": 0.1, "B.x0": 0.0}
    if mode == "displacement":
        p.update({"A.k_c": 3.0, "A.c_c": 0.1})
    p.update(params or {})
    return two_mass_ssp(folder, fmus, mode, p, ("orchtest_oscillator",) * 2, OSC_CONNECTORS,
                        stop=2.0)


def two_mass_ssp(folder, fmus, mode, values, kinds, connectors, stop, archive=True):
    """Two masses A, B in two FMUs of ``kinds`` with the same ``connectors``, parameter values
    ``values`` bound from ``resources/base.ssv``. 'force': A gets B's coupling force F_c;
    'displacement': each gets the other's x and v (and computes the coupling itself)."""
    from orchestrator.ssv import write_ssv
    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    write_ssv(folder / "resources" / "base.ssv", values, name="base")
    conns = [("A", "x", "B", "x_p"), ("A", "v", "B", "v_p")]
    conns += ([("B", "F_c", "A", "F_ext")] if mode == "force" else
              [("B", "x", "A", "x_p"), ("B", "v", "A", "v_p")])
    return write_ssp(folder, [("A", kinds[0], connectors, ""), ("B", kinds[1], connectors, "")],
                     conns, fmus=fmus, bindings=binding("resources/base.ssv"),
                     default=(0.0, stop), archive=archive)


def oscillator_reference(t, params=None, mode="force"):
    """Exact solution of the coupled 2-mass system (same parameters as oscillator_ssp)."""
    import numpy as np
    from scipy.linalg import expm
    p = {"A.m": 1.0, "A.k": 4.0, "A.c": 0.1, "A.x0": 1.0, "A.v0": 0.0,
         "B.m": 2.0, "B.k": 1.0, "B.c": 0.2, "B.k_c": 3.0, "B.c_c": 0.1, "B.x0": 0.0,
         "B.v0": 0.0}
    p.update(params or {})
    kc, cc = p["B.k_c"], p["B.c_c"]
    m1, m2 = p["A.m"], p["B.m"]
    A = np.array([[0, 1, 0, 0],
                  [-(p["A.k"] + kc) / m1, -(p["A.c"] + cc) / m1, kc / m1, cc / m1],
                  [0, 0, 0, 1],
                  [kc / m2, cc / m2, -(p["B.k"] + kc) / m2, -(p["B.c"] + cc) / m2]])
    s0 = np.array([p["A.x0"], p["A.v0"], p["B.x0"], p["B.v0"]])
    return np.array([expm(A * ti) @ s0 for ti in t])
