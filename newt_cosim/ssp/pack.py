"""Pack the Newt SSP archive: ``SystemStructure.ssd`` + ``resources/*.fmu`` + ``resources/*.ssv``.

Layout of the archive (SSP 1.0, sec. 3 "SSP package"): the default SSD at the root and every
file it references under ``resources/``: the component sources ``resources/<Name>.fmu``, their
component-level parameter bindings ``resources/baseline/<Name>.ssv`` (plain variable names), and
the named parameter sets ``resources/baseline.ssv``, ``resources/temporary-geometry.ssv`` (names
``Component.variable``, not bound; for ``--parameter-set``).

The archives go to ``build/ssp/`` of the source checkout unless a path is given; the SSP sources
are the checkout's ``ssp/`` (both resolved by :mod:`newt_cosim.paths`, never inside the package).
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Mapping

from newt_cosim import paths
from newt_cosim.ssp import generate

__all__ = ["default_ssp", "native_ssp", "fmi3_ssp", "variant_ssp", "native_variant_ssp",
           "pack_ssp", "pack_variant_ssp", "pack_all"]


def default_ssp(build: str | Path | None = None) -> Path:
    """``BUILD/ssp/NewtFrontSuspension.ssp`` (BUILD default: ``build/`` of the root)."""
    return Path(build if build is not None else paths.build_dir()) / "ssp" / \
        f"{generate.SSD_NAME}.ssp"


def native_ssp(build: str | Path | None = None) -> Path:
    """``BUILD/ssp/NewtFrontSuspension-native.ssp``: the same system over the native twins."""
    return default_ssp(build).with_name(f"{generate.SSD_NAME}-native.ssp")


def fmi3_ssp(build: str | Path | None = None) -> Path:
    """``BUILD/ssp/NewtFrontSuspension-fmi3.ssp``: the same system over the FMI 3.0 native twins
    (the SSD names no FMI version: the same SSD, FMI 3.0 FMUs in ``resources/``)."""
    return default_ssp(build).with_name(f"{generate.SSD_NAME}-fmi3.ssp")


def variant_ssp(build: str | Path | None = None) -> Path:
    """``BUILD/ssp/NewtWithGyro.ssp`` (BUILD default: ``build/`` of the root)."""
    return Path(build if build is not None else paths.build_dir()) / "ssp" / \
        f"{generate.VARIANT_SSD_NAME}.ssp"


def native_variant_ssp(build: str | Path | None = None) -> Path:
    """``BUILD/ssp/NewtWithGyro-native.ssp``: the gyro variant over the native twins."""
    return variant_ssp(build).with_name(f"{generate.VARIANT_SSD_NAME}-native.ssp")


def _sources(ssp_dir) -> tuple[Path, bool]:
    """``(folder, is the checkout's committed ssp/)`` of an ``ssp_dir`` argument (None: it)."""
    if ssp_dir is None:
        return paths.ssp_dir("packing the SSP"), True
    ssp_dir = Path(ssp_dir)
    try:
        return ssp_dir, ssp_dir.resolve() == paths.ssp_dir().resolve()
    except paths.SourceCheckoutError:
        return ssp_dir, False


def _check_sources(who, names, fmu_paths, ssd, res, ssp_dir, committed) -> None:
    """Every component has an existing FMU, every SSP source file exists, and the committed ssp/
    is up to date with its generator; raise naming what is missing otherwise."""
    missing = [name for name in names if name not in fmu_paths]
    if missing:
        raise FileNotFoundError(f"{who}: no FMU given for component(s) {', '.join(missing)}")
    for name in names:
        if not Path(fmu_paths[name]).is_file():
            raise FileNotFoundError(f"{who}: FMU of component '{name}' not found: "
                                    f"{fmu_paths[name]}")
    for path in [ssd] + [p for _, p in res]:
        if not path.is_file():
            raise FileNotFoundError(f"{who}: SSP source not found: {path} "
                                    f"(run python -m newt_cosim.ssp.generate)")
    if committed:
        problems = generate.check(ssp_dir)
        if problems:
            raise ValueError(f"{who}: ssp/ is out of date with newt_physics.parameters; run "
                             "python -m newt_cosim.ssp.generate\n" + "\n".join(problems))


def pack_ssp(fmu_paths: Mapping[str, str | Path], out: str | Path | None = None,
             ssp_dir: str | Path | None = None) -> Path:
    """Write the SSP zip.

    Parameters
    ----------
    fmu_paths : ``{component name: path to its .fmu}``, e.g. ``build_fmus.build_all(...)``; must
        hold every component of ``generate.COMPONENTS`` (extra entries are ignored)
    out : archive path (default :func:`default_ssp`); a path without the ``.ssp`` suffix is
        taken as the build root and the archive goes to ``out/ssp/NewtFrontSuspension.ssp``
    ssp_dir : folder with ``SystemStructure.ssd`` and the ``.ssv`` files (default: ``ssp/`` of
        the source checkout, which must then be up to date with :mod:`newt_cosim.ssp.generate`)

    Returns
    -------
    Path of the written archive.

    Raises
    ------
    FileNotFoundError
        naming the missing FMU or SSP source file (``paths.SourceCheckoutError`` without
        ``ssp_dir`` outside a source checkout).
    ValueError
        if the committed SSP sources are out of date with their generator.
    """
    ssp_dir, committed = _sources(ssp_dir)
    ssd = ssp_dir / "SystemStructure.ssd"
    res = _ssv_resources(ssp_dir, generate.COMPONENTS)
    _check_sources("pack_ssp", generate.COMPONENTS, fmu_paths, ssd, res, ssp_dir, committed)
    return _write_archive(_archive_path(out, default_ssp), ssd, res,
                          {name: fmu_paths[name] for name in generate.COMPONENTS})


def pack_variant_ssp(fmu_paths: Mapping[str, str | Path], out: str | Path | None = None,
                     ssp_dir: str | Path | None = None) -> Path:
    """Write the ``NewtWithGyro`` SSP (ssp/gyro_slot.md): the five Newt FMUs + GyroStabilizer.

    Layout: ``SystemStructure.ssd`` from ``ssp/NewtWithGyro/``, ``resources/<Name>.fmu`` of the
    six components, the five Newt components' bindings ``resources/baseline/<Name>.ssv``, the
    Newt parameter sets ``resources/baseline.ssv`` and ``resources/temporary-geometry.ssv`` (the
    same files as the default SSP) and the stand-in's gust ``resources/gyro_gust.ssv``. ``out``
    (default :func:`variant_ssp`) without the ``.ssp`` suffix is the build root (archive
    ``out/ssp/NewtWithGyro.ssp``). Raises as :func:`pack_ssp`.
    """
    ssp_dir, committed = _sources(ssp_dir)
    names = list(generate.variant_components())
    vdir = ssp_dir / generate.VARIANT_DIR
    ssd = vdir / "SystemStructure.ssd"
    res = _ssv_resources(ssp_dir, generate.COMPONENTS) + [
        (f"resources/{generate.GYRO_GUST_SSV}", vdir / generate.GYRO_GUST_SSV)]
    _check_sources("pack_variant_ssp", names, fmu_paths, ssd, res, ssp_dir, committed)
    return _write_archive(_archive_path(out, variant_ssp), ssd, res,
                          {name: fmu_paths[name] for name in names})


def pack_all(fmu_paths: Mapping[str, str | Path], build: str | Path | None = None,
             native_paths: Mapping[str, str | Path] | None = None,
             fmi3_paths: Mapping[str, str | Path] | None = None) -> list[Path]:
    """The SSPs into ``BUILD/ssp/`` from the checkout's ``ssp/``: the Newt system, its native
    twin (the same SSD over ``native_paths``, if every component has one) and its FMI 3.0
    native twin (over ``fmi3_paths``, likewise), and the variants whose extra FMU was built
    (GyroStabilizer, HalfVehicleBody; NewtWithGyro also over the native twins, NewtHalfVehicle
    also over the native and the FMI 3.0 twins, if every one of their FMUs has one); return
    the archive paths."""
    build = Path(build) if build is not None else paths.build_dir()
    out = [pack_ssp(fmu_paths, default_ssp(build))]
    if native_paths and all(c in native_paths for c in generate.COMPONENTS):
        out.append(pack_ssp(native_paths, native_ssp(build)))
    if fmi3_paths and all(c in fmi3_paths for c in generate.COMPONENTS):
        out.append(pack_ssp(fmi3_paths, fmi3_ssp(build)))
    if generate.GYRO in fmu_paths:
        out.append(pack_variant_ssp(fmu_paths, variant_ssp(build)))
    if native_paths and all(n in native_paths for n in generate.variant_components()):
        out.append(pack_variant_ssp(native_paths, native_variant_ssp(build)))
    from newt_cosim.ssp import half as ssp_half  # the half-vehicle variant, if its body was built

    if ssp_half.BODY in fmu_paths:
        out.append(ssp_half.pack(fmu_paths, ssp_half.default_ssp(build)))
    if native_paths and all(n in native_paths for n in ssp_half.fmu_names()):
        out.append(ssp_half.pack(native_paths, ssp_half.native_ssp(build)))
    if fmi3_paths and all(n in fmi3_paths for n in ssp_half.fmu_names()):
        out.append(ssp_half.pack(fmi3_paths, ssp_half.fmi3_ssp(build)))
    return out


def _ssv_resources(ssp_dir: Path, components) -> list[tuple[str, Path]]:
    """``[(arcname, source path)]`` of the named parameter sets and the components' bound
    shares (``resources/baseline/<Name>.ssv``)."""
    res = [(f"resources/{n}.ssv", ssp_dir / f"{n}.ssv") for n in generate.PARAMETER_SET_NAMES]
    for comp in components:
        rel = generate.component_ssv_name(comp)
        res.append((f"resources/{rel}", ssp_dir / rel))
    return res


def _archive_path(out, default) -> Path:
    """``out`` if it names an .ssp, else ``default(out)`` (out = a build root; None: build/)."""
    if out is None:
        return default()
    out = Path(out)
    return out if out.suffix.lower() == ".ssp" else default(out)


def _write_archive(out: Path, ssd: Path, files, fmus: Mapping[str, str | Path]) -> Path:
    """Zip ``ssd`` as SystemStructure.ssd, ``files`` [(arcname, path)] and
    ``resources/<name>.fmu``."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(ssd, "SystemStructure.ssd")
        for arcname, path in files:
            zf.write(path, arcname)
        for name, path in fmus.items():
            # FMUs are zips already: store them, don't deflate twice
            zf.write(path, f"resources/{name}.fmu", compress_type=zipfile.ZIP_STORED)
    tmp.replace(out)  # atomic: a reader never sees a half-written archive
    return out
