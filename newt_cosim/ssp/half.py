"""The ``NewtHalfVehicle`` SSP variant: the pitch-plane half vehicle.

Components: TorqueProfile, RigidLongitudinal, RoadProfile (front tyre), RoadProfileRear (the
same RoadProfile FMU under the rear tyre: its ``x`` is ``RigidLongitudinal.x - b`` through an
``ssc:LinearTransformation`` offset, so the rear wheel sees the road a wheelbase later),
FrontKinematics (the front linkage, unchanged) and HalfVehicleBody::

    TorqueProfile.T_f/T_r -> RigidLongitudinal -x-> RoadProfile -y_g-> HalfVehicleBody.y_gf
                             RigidLongitudinal -x - b-> RoadProfileRear -y_g-> HalfVehicleBody.y_gr
    RigidLongitudinal.a, F_D, F_r -> HalfVehicleBody;  RigidLongitudinal.F_f -> FrontKinematics
    HalfVehicleBody.wheel_travel_f, dN_f -> FrontKinematics -F_u-> HalfVehicleBody.F_link_f

Sources in ``ssp/NewtHalfVehicle/`` (generated with the others by
``python -m newt_cosim.ssp.generate``): ``SystemStructure.ssd`` binding every component to
``half-vehicle/<Component>.ssv`` (the Table 4.1 mass), and the named sets ``half-vehicle.ssv`` /
``half-vehicle-adams.ssv`` (Table 7.1's 322 kg) and ``half-vehicle-sine-sweep.ssv`` (the Table 4.1
mass at 100 kph on the ADAMS ``sine_sweep`` road, :mod:`newt_cosim.sine_sweep`) for
``--parameter-set``. Values come from
``newt_physics.parameters`` and the default
scenario (:mod:`newt_cosim.scenario`: manoeuvre, pothole, unilateral tyres).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

from newt_cosim import paths, scenario
from newt_cosim.ssp import generate as ssp_gen
from newt_cosim.ssp import pack as ssp_pack
from newt_fmu_front_kinematics import FrontKinematics
from newt_fmu_half_vehicle_body import HalfVehicleBody
from newt_fmu_rigid_longitudinal import RigidLongitudinal
from newt_fmu_road_profile import RoadProfile
from newt_fmu_torque_profile import TorqueProfile
from newt_physics import parameters as P

__all__ = ["DIR", "SSD_NAME", "BODY", "REAR_ROAD", "COMPONENTS", "CONNECTIONS", "SETS",
           "SWEEP_SET", "physics_set", "component_parameters", "ssd_text", "generated_files",
           "default_ssp", "native_ssp", "fmi3_ssp", "fmu_names", "pack"]

DIR = SSD_NAME = "NewtHalfVehicle"
BODY = "HalfVehicleBody"
REAR_ROAD = "RoadProfileRear"
BOUND_SET = "half-vehicle"
SWEEP_SET = "half-vehicle-sine-sweep"
SETS = ("half-vehicle", "half-vehicle-adams", SWEEP_SET)
# SSP set -> its newt_physics set (the others: the same name)
PHYSICS_SETS = {SWEEP_SET: "half-vehicle"}

# component -> FMU class (RoadProfileRear is a second instance of RoadProfile.fmu)
CLASSES = {"TorqueProfile": TorqueProfile, "RigidLongitudinal": RigidLongitudinal,
           "RoadProfile": RoadProfile, REAR_ROAD: RoadProfile,
           "FrontKinematics": FrontKinematics, BODY: HalfVehicleBody}
COMPONENTS = {name: ssp_gen.connectors(cls) for name, cls in CLASSES.items()}
SOURCES = {REAR_ROAD: "resources/RoadProfile.fmu"}


def _rear_offset(set_name: str = BOUND_SET) -> tuple[float, float]:
    return (1.0, -P.parameter_set(set_name)["b"])


CONNECTIONS = [
    ("TorqueProfile", "T_f", "RigidLongitudinal", "T_f"),
    ("TorqueProfile", "T_r", "RigidLongitudinal", "T_r"),
    ("RigidLongitudinal", "x", "RoadProfile", "x"),
    ("RigidLongitudinal", "x", REAR_ROAD, "x", _rear_offset()),
    ("RoadProfile", "y_g", BODY, "y_gf"),
    (REAR_ROAD, "y_g", BODY, "y_gr"),
    ("RigidLongitudinal", "a", BODY, "a"),
    ("RigidLongitudinal", "F_D", BODY, "F_D"),
    ("RigidLongitudinal", "F_r", BODY, "F_r"),
    ("RigidLongitudinal", "F_f", "FrontKinematics", "F_f"),
    (BODY, "wheel_travel_f", "FrontKinematics", "wheel_travel"),
    (BODY, "dN_f", "FrontKinematics", "dN_f"),
    ("FrontKinematics", "F_u", BODY, "F_link_f"),
]

_DESCRIPTION = ("Newt pitch-plane half vehicle: rigid longitudinal model, road under both tyres, "
                "front four-bar anti-dive kinematics, sprung heave/pitch with the Table 6.1 rear "
                "swing arm (Lange, KTH 2015, sec. 7.2's proposed refinement)")


def physics_set(set_name: str = BOUND_SET) -> P.ParameterSet:
    """The ``newt_physics`` parameter set of SSP set ``set_name``."""
    return P.parameter_set(PHYSICS_SETS.get(set_name, set_name))


def component_parameters(set_name: str = BOUND_SET) -> dict[str, tuple[str, object, str | None,
                                                                        str]]:
    """``"Component.variable" -> (type, value, unit, source)`` of one set (as
    ``ssp_gen.component_parameters``): physics values by name, the scenario's for the rest."""
    ps = physics_set(set_name)
    extra = scenario.component_values(ps)
    extra = {k: v for k, v in extra.items() if k.split(".")[0] in COMPONENTS}
    sources = {}
    if set_name == SWEEP_SET:  # the road of the sine sweep run instead of the pothole
        from newt_cosim import sine_sweep

        extra = {k: v for k, v in extra.items() if not k.startswith("RoadProfile.")}
        for key, (value, src) in sine_sweep.run_values(ps).items():
            extra[key] = value
            sources[key] = sources[key.replace("RoadProfile.", f"{REAR_ROAD}.")] = src
    extra.update({f"{REAR_ROAD}.{k.split('.', 1)[1]}": v for k, v in extra.items()
                  if k.startswith("RoadProfile.")})
    extra[f"{BODY}.tyre_lift_off"] = scenario.DEFAULT.tyre_lift_off
    out: dict[str, tuple[str, object, str | None, str]] = {}
    for comp, conns in COMPONENTS.items():
        for name, kind, typ, unit in conns:
            if kind != "parameter":
                continue
            key = f"{comp}.{name}"
            if key in extra:
                out[key] = (typ, extra[key], unit,
                            sources.get(key, "scenario (newt_cosim/scenario.py)"))
            elif name in ps:
                meta = ps.meta(name)
                if meta.unit != unit:
                    raise ValueError(f"unit mismatch for {key}: interface '{unit}', "
                                     f"newt_physics.parameters '{meta.unit}'")
                out[key] = (typ, ps[name], unit, meta.source)
    return out


def _component_ssv_text(component: str, set_name: str) -> str:
    prefix = component + "."
    values = {k[len(prefix):]: v for k, v in component_parameters(set_name).items()
              if k.startswith(prefix)}
    return ssp_gen._ssv_xml(set_name, values)


def ssd_text() -> str:
    """The variant's SSD: components bound to ``resources/half-vehicle/<Component>.ssv``."""
    bindings = {c: f"resources/{BOUND_SET}/{c}.ssv" for c in COMPONENTS}
    return ssp_gen._ssd_text(SSD_NAME, _DESCRIPTION, COMPONENTS, CONNECTIONS, SOURCES, bindings)


def generated_files() -> dict[str, str]:
    """``{path in ssp/: text}`` of the variant's sources."""
    files = {f"{DIR}/SystemStructure.ssd": ssd_text()}
    for name in SETS:
        files[f"{DIR}/{name}.ssv"] = ssp_gen._ssv_xml(name, component_parameters(name))
    for comp in COMPONENTS:
        files[f"{DIR}/{BOUND_SET}/{comp}.ssv"] = _component_ssv_text(comp, BOUND_SET)
    return files


def default_ssp(build: str | Path | None = None) -> Path:
    """``BUILD/ssp/NewtHalfVehicle.ssp`` (BUILD default: ``build/`` of the root)."""
    return Path(build if build is not None else paths.build_dir()) / "ssp" / f"{SSD_NAME}.ssp"


def native_ssp(build: str | Path | None = None) -> Path:
    """``BUILD/ssp/NewtHalfVehicle-native.ssp``: the same system over the native twins."""
    return default_ssp(build).with_name(f"{SSD_NAME}-native.ssp")


def fmi3_ssp(build: str | Path | None = None) -> Path:
    """``BUILD/ssp/NewtHalfVehicle-fmi3.ssp``: the same system over the FMI 3.0 native twins."""
    return default_ssp(build).with_name(f"{SSD_NAME}-fmi3.ssp")


def fmu_names() -> list[str]:
    """The FMUs of the variant (RoadProfile once: both road components use it)."""
    return sorted({cls.__name__ for cls in CLASSES.values()})


def pack(fmu_paths: Mapping[str, str | Path], out: str | Path | None = None,
         ssp_dir: str | Path | None = None) -> Path:
    """Write ``NewtHalfVehicle.ssp``: the SSD, ``resources/<FMU>.fmu`` (RoadProfile once, used
    by both road components), the bound ``resources/half-vehicle/*.ssv`` and the named sets.
    Raises as ``ssp_pack.pack_ssp``."""
    ssp_dir, committed = ssp_pack._sources(ssp_dir)
    vdir = ssp_dir / DIR
    fmus = fmu_names()
    res = [(f"resources/{n}.ssv", vdir / f"{n}.ssv") for n in SETS]
    res += [(f"resources/{BOUND_SET}/{c}.ssv", vdir / BOUND_SET / f"{c}.ssv") for c in COMPONENTS]
    ssd = vdir / "SystemStructure.ssd"
    ssp_pack._check_sources("ssp.half.pack", fmus, fmu_paths, ssd, res, ssp_dir, committed)
    return ssp_pack._write_archive(ssp_pack._archive_path(out, default_ssp), ssd, res,
                                   {name: fmu_paths[name] for name in fmus})
