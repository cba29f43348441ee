"""Open SSP packages safely and read their System Structure Description (SSD).

An SSP may be given as a ``.ssp`` zip archive, an unpacked folder containing
``SystemStructure.ssd``, or a bare ``.ssd`` file (resources relative to its folder).
Archives are extracted into a private temporary directory that is removed on close; every
member is checked first (no ``..``, no absolute path, no symlink, size and compression-ratio
limits) and the byte count is enforced again while extracting, so a lying zip header cannot
inflate past the limits. XML is parsed with :mod:`defusedxml` (no DTD entities, no external
references).

Only the flat subset of SSP 1.0 that a fixed-step FMI 2.0 master needs is read:
components of type ``application/x-fmu-sharedlibrary``, their connectors (kind, type, unit),
connections (with ``ssc:LinearTransformation`` and ``suppressUnitConversion``),
``ssc:Units``, ``ParameterBindings`` (external ``.ssv`` or inline), ``DefaultExperiment``
and annotations. Nested systems, signal dictionaries and parameter mappings are refused
with an :class:`~orchestrator.errors.SSPError`.
"""

import dataclasses
import hashlib
import math
import os
import shutil
import stat
import tempfile
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from xml.etree import ElementTree as ET

from defusedxml import ElementTree as DET
from defusedxml.common import DefusedXmlException

from .errors import SSPError, UnsafeArchiveError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
}
SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
CONNECTOR_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

# Archive limits (stated, overridable per call): an SSP with FMUs is typically a few MB.
MAX_MEMBERS = 10_000
MAX_MEMBER_BYTES = 512 * 2**20        # one uncompressed member
MAX_TOTAL_BYTES = 2 * 2**30           # whole archive, uncompressed
MAX_RATIO = 200                       # uncompressed / compressed, for members > RATIO_MIN_BYTES
RATIO_MIN_BYTES = 2**20
MAX_XML_BYTES = 64 * 2**20            # one SSD / SSV / modelDescription.xml


def _q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


# --------------------------------------------------------------------------- data model

@dataclasses.dataclass
class UnitDef:
    """An SSP/FMI unit: SI exponents plus ``value_SI = factor * value + offset``."""
    name: str
    exponents: tuple = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0


@dataclasses.dataclass
class Connector:
    name: str
    kind: str                 # input, output, parameter, calculatedParameter, inout
    type: str | None = None   # Real, Integer, ... (None: not declared in the SSD)
    unit: str | None = None
    line: int | None = None   # source line, for messages


@dataclasses.dataclass
class ParameterValue:
    name: str
    type: str
    value: object
    unit: str | None = None
    line: int | None = None


@dataclasses.dataclass
class ParameterBinding:
    """A ``ssd:ParameterBinding``: values from ``source`` (a .ssv path) or inline values."""
    source: str | None
    prefix: str = ""
    inline: list | None = None     # list[ParameterValue] for inline ssv:ParameterSet
    element: str = ""              # where it was declared, for messages
    line: int | None = None


@dataclasses.dataclass
class Component:
    name: str
    source: str
    type: str = FMU_TYPE
    connectors: dict = dataclasses.field(default_factory=dict)   # name -> Connector
    parameter_bindings: list = dataclasses.field(default_factory=list)
    annotations: list = dataclasses.field(default_factory=list)
    step_multiple: int = 1     # communication step = step_multiple * macro step (multi-rate: later)
    line: int | None = None


@dataclasses.dataclass
class Connection:
    start_element: str | None
    start_connector: str
    end_element: str | None
    end_connector: str
    factor: float | None = None     # ssc:LinearTransformation, None if absent
    offset: float | None = None
    suppress_unit_conversion: bool = False
    line: int | None = None

    @property
    def label(self):
        return (f"{self.start_element}.{self.start_connector} -> "
                f"{self.end_element}.{self.end_connector}")


@dataclasses.dataclass
class SSD:
    """The parsed SystemStructure.ssd (flat system)."""
    path: Path
    name: str
    version: str
    system_name: str
    components: dict          # name -> Component, in document order
    connections: list
    units: dict               # name -> UnitDef
    parameter_bindings: list  # system-level bindings (names 'Component.variable')
    start_time: float | None = None
    stop_time: float | None = None
    annotations: list = dataclasses.field(default_factory=list)


# --------------------------------------------------------------------------- archives

def _check_member_name(name, archive=None):
    """Reject names that could escape the extraction directory."""
    if not name or "\x00" in name:
        raise UnsafeArchiveError(f"empty or NUL-containing member name {name!r}", file=archive)
    norm = name.replace("\\", "/")
    p = PurePosixPath(norm)
    if norm.startswith("/") or (len(norm) > 1 and norm[1] == ":"):
        raise UnsafeArchiveError(f"absolute path in archive member {name!r}", file=archive)
    if any(part == ".." for part in p.parts):
        raise UnsafeArchiveError(f"path traversal ('..') in archive member {name!r}",
                                 file=archive)


def check_members(zf, archive, *, max_members=MAX_MEMBERS, max_member_bytes=MAX_MEMBER_BYTES,
                  max_total_bytes=MAX_TOTAL_BYTES, max_ratio=MAX_RATIO, dest=None):
    """Check every member of an open :class:`zipfile.ZipFile` before anything is extracted.

    Refuses names with ``..`` or an absolute/drive path, symlinks and other special files,
    and the size limits on the sizes the headers declare (the real byte count is enforced
    again while extracting, since headers may lie). Returns the member list.

    Raises
    ------
    UnsafeArchiveError
    """
    infos = zf.infolist()
    if len(infos) > max_members:
        raise UnsafeArchiveError(f"archive has {len(infos)} members > limit {max_members}",
                                 file=archive)
    total = 0
    for info in infos:
        _check_member_name(info.filename, archive)
        fmt = stat.S_IFMT(info.external_attr >> 16)   # 0: no type recorded = plain file
        if fmt and fmt not in (stat.S_IFREG, stat.S_IFDIR):
            kind = "symlink" if fmt == stat.S_IFLNK else "special file"
            raise UnsafeArchiveError(f"{kind} in archive: {info.filename!r} (symlink or special "
                                     "file members are refused)", file=archive,
                                     element=info.filename)
        if info.file_size > max_member_bytes:
            raise UnsafeArchiveError(
                f"member {info.filename!r} is {info.file_size} bytes > limit "
                f"{max_member_bytes}", file=archive, element=info.filename)
        if (info.file_size > RATIO_MIN_BYTES
                and info.file_size > max_ratio * max(info.compress_size, 1)):
            raise UnsafeArchiveError(
                f"member {info.filename!r} compression ratio exceeds {max_ratio} "
                f"({info.file_size} / {info.compress_size} bytes; zip bomb?)", file=archive,
                element=info.filename)
        total += info.file_size
        if total > max_total_bytes:
            raise UnsafeArchiveError(f"archive expands to more than {max_total_bytes} bytes",
                                     file=archive)
        if dest is not None:
            target = (dest / info.filename.replace("\\", "/")).resolve()
            if target != dest and dest not in target.parents:
                raise UnsafeArchiveError(f"member {info.filename!r} escapes the target folder",
                                         file=archive, element=info.filename)
    return infos


def safe_extract(archive, dest, *, max_members=MAX_MEMBERS, max_member_bytes=MAX_MEMBER_BYTES,
                 max_total_bytes=MAX_TOTAL_BYTES, max_ratio=MAX_RATIO, display=None):
    """Extract a zip archive after checking every member (:func:`check_members`).

    Parameters
    ----------
    archive : path-like
        The zip file (.ssp or .fmu).
    dest : path-like
        Existing, empty target directory.
    max_members, max_member_bytes, max_total_bytes, max_ratio
        Limits; exceeding any raises :class:`UnsafeArchiveError`.
    display : str, optional
        Name of the archive in messages (default: its path).

    Raises
    ------
    UnsafeArchiveError
        Path traversal, absolute path, symlink or other special file, size/ratio limit.
    SSPError
        The file is not a readable zip archive.
    """
    archive = Path(archive)
    name = display or archive
    dest = Path(dest).resolve()
    try:
        zf = zipfile.ZipFile(archive)
    except (zipfile.BadZipFile, OSError) as exc:
        raise SSPError(f"not a readable zip archive: {exc}", file=name) from None
    with zf:
        infos = check_members(zf, name, max_members=max_members,
                              max_member_bytes=max_member_bytes,
                              max_total_bytes=max_total_bytes, max_ratio=max_ratio, dest=dest)
        written = 0
        for info in infos:
            target = dest / info.filename.replace("\\", "/")
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            n = 0
            try:
                with zf.open(info) as src, open(target, "wb") as out:
                    # count real bytes: the header sizes above may lie
                    while chunk := src.read(1 << 20):
                        n += len(chunk)
                        written += len(chunk)
                        if n > max_member_bytes or written > max_total_bytes:
                            raise UnsafeArchiveError(
                                f"member {info.filename!r} inflates beyond the size limits",
                                file=name, element=info.filename)
                        out.write(chunk)
            except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
                raise SSPError(f"corrupt archive member {info.filename!r}: {exc}", file=name,
                               element=info.filename) from None


def sha256_file(path):
    """Hex SHA-256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def sha256_tree(folder):
    """Hex SHA-256 over the sorted relative paths and contents of all files in a folder."""
    h = hashlib.sha256()
    folder = Path(folder)
    for p in sorted(q for q in folder.rglob("*") if q.is_file()):
        h.update(p.relative_to(folder).as_posix().encode() + b"\0")
        h.update(sha256_file(p).encode())
    return h.hexdigest()


class SSPPackage:
    """An opened SSP: ``root`` folder, ``ssd_path``, ``sha256``; use as a context manager.

    Archives are extracted into a private temporary folder (mode 0700, from
    :func:`tempfile.mkdtemp`), removed by :meth:`close`, or leased from an
    :class:`~orchestrator.cache.ExtractionCache` and given back by :meth:`close`. Errors
    leaving the ``with`` block name files as ``archive.ssp!member`` (:meth:`relocate`), not by
    the temporary path.
    """

    def __init__(self, path, cache=None, **limits):
        self.source = Path(path)
        self._tmp = None
        self._cache = None      # the ExtractionCache the extracted folder is leased from
        if not self.source.exists():
            raise SSPError("SSP not found", file=self.source)
        if self.source.is_dir():
            self.root = self.source
            self.ssd_path = self.source / SSD_NAME
            self.sha256 = sha256_tree(self.source)
        elif self.source.suffix.lower() == ".ssd":
            self.root = self.source.parent
            self.ssd_path = self.source
            self.sha256 = sha256_file(self.source)
        else:
            self.sha256 = sha256_file(self.source)
            if cache is not None:
                self.root = cache.acquire(self.source, self.sha256, **limits)
                self._tmp, self._cache = str(self.root), cache
            else:
                self._tmp = tempfile.mkdtemp(prefix="orchestrator_ssp_")
                self.root = Path(self._tmp)
                try:
                    safe_extract(self.source, self._tmp, **limits)
                except BaseException:
                    self.close()
                    raise
            self.ssd_path = self.root / SSD_NAME
        if not self.ssd_path.is_file():
            self.close()
            where = "archive" if self._archive else "folder"
            raise SSPError(f"{SSD_NAME} missing at the root of the {where}", file=self.source)

    @property
    def _archive(self):
        return self.source.is_file() and self.source.suffix.lower() != ".ssd"

    def display(self, path):
        """How ``path`` is named in messages: ``archive.ssp!member`` for a file extracted
        from an archive, else the path itself."""
        text = str(path)
        if self._archive:
            for root in {str(self.root), str(Path(self.root).resolve())}:
                if text == root:
                    return str(self.source)
                if text.startswith(root + os.sep):
                    return f"{self.source}!{text[len(root) + 1:].replace(os.sep, '/')}"
        return text

    def relocate(self, error):
        """Rewrite the temporary extraction paths in an error's file and message."""
        if error.file is not None:
            error.file = self.display(error.file)
        if self._archive:
            for root in {str(self.root), str(Path(self.root).resolve())}:
                error.message = error.message.replace(root + os.sep, f"{self.source}!")
        return error

    def resolve(self, uri, element=None, line=None):
        """Absolute path of a resource referenced from the SSD (relative URI or file path)."""
        ref = uri[5:] if uri.startswith("file:") else uri
        ref = ref.lstrip("/") if uri.startswith("file:///") and os.name == "nt" else ref
        p = Path(ref)
        p = p if p.is_absolute() else (self.ssd_path.parent / p)
        if not p.exists():
            raise SSPError(f"resource {uri!r} not found", file=self.ssd_path, element=element,
                           line=line)
        if not p.is_file():
            raise SSPError(f"resource {uri!r} is not a file", file=self.ssd_path,
                           element=element, line=line)
        return p

    def close(self):
        if self._tmp is not None:
            if self._cache is not None:
                self._cache.release(self._tmp)   # read-only use: kept if unchanged
            else:
                shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = self._cache = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        from .errors import OrchestratorError
        if isinstance(exc, OrchestratorError):
            self.relocate(exc)
        self.close()


def open_ssp(path, cache=None, **limits):
    """Open an ``.ssp`` archive, an SSP folder or a bare ``.ssd``; returns :class:`SSPPackage`.

    ``cache``: an :class:`~orchestrator.cache.ExtractionCache` to lease the extracted archive
    from (reused by the next run of the same file) instead of a temporary folder."""
    return SSPPackage(path, cache=cache, **limits)


# --------------------------------------------------------------------------- XML

class _Element(ET.Element):
    """An element that knows its source line (``sourceline``), for messages."""
    sourceline = None


class _LineParser(DET.DefusedXMLParser):
    """defusedxml's parser (pure-Python expat driver) recording each element's line."""

    def _start(self, tag, attr_list):
        el = super()._start(tag, attr_list)
        el.sourceline = self.parser.CurrentLineNumber
        return el


def line_of(el):
    """Source line of an element parsed by :func:`parse_xml` (None if unknown)."""
    return getattr(el, "sourceline", None)


def parse_xml(path, display=None):
    """Parse an XML file with defusedxml; entity declarations and external refs are refused.

    Elements carry their source line (:func:`line_of`). Files over ``MAX_XML_BYTES`` are
    refused before parsing.
    """
    name = display or path
    try:
        size = os.path.getsize(path)
        if size > MAX_XML_BYTES:
            raise SSPError(f"XML file is {size} bytes > limit {MAX_XML_BYTES}", file=name)
        with open(path, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise SSPError(f"cannot read XML: {exc.strerror or exc}", file=name) from None
    parser = _LineParser(target=ET.TreeBuilder(element_factory=_Element), forbid_dtd=False,
                         forbid_entities=True, forbid_external=True)
    try:
        parser.feed(data)
        return parser.close()
    except DefusedXmlException as exc:
        raise SSPError(f"forbidden XML construct ({type(exc).__name__}): entities and "
                       "external references are not allowed", file=name,
                       line=_expat_line(parser)) from None
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise SSPError(f"malformed XML: {_strip_position(str(exc))}", file=name,
                       line=line) from None


def _expat_line(parser):
    try:
        return parser.parser.CurrentLineNumber
    except Exception:   # pragma: no cover - parser already closed
        return None


def _strip_position(text):
    # 'mismatched tag: line 3, column 2' -> 'mismatched tag' (the line is in the prefix)
    head, sep, tail = text.rpartition(": line ")
    return head if sep and tail.replace(",", " ").split()[0].isdigit() else text


def _err(message, path, el=None, where=None, cls=SSPError):
    return cls(message, file=path, element=where, line=line_of(el) if el is not None else None)


def _float(el, attr, default, path, where):
    raw = el.get(attr)
    if raw is None:
        return default
    try:
        v = float(raw)
    except ValueError:
        raise _err(f"attribute {attr}={raw!r} is not a number", path, el, where) from None
    if not math.isfinite(v):
        raise _err(f"attribute {attr}={raw!r} is not finite", path, el, where)
    return v


def read_units(units_el, path):
    """``ssc:Units`` -> dict name -> UnitDef."""
    units = {}
    if units_el is None:
        return units
    for u in units_el.findall(_q("ssc", "Unit")):
        name = u.get("name")
        b = u.find(_q("ssc", "BaseUnit"))
        where = f"Unit '{name}'"
        if name is None or b is None:
            raise _err("Unit needs a name and a BaseUnit", path, u, where)
        exps = []
        for k in BASE_UNITS:
            try:
                exps.append(int(b.get(k, "0")))
            except ValueError:
                raise _err(f"BaseUnit exponent {k}={b.get(k)!r} is not an integer", path, b,
                           where) from None
        factor = _float(b, "factor", 1.0, path, where)
        if factor == 0.0:
            raise _err("BaseUnit factor must not be 0", path, b, where)
        units[name] = UnitDef(name, tuple(exps), factor, _float(b, "offset", 0.0, path, where))
    return units


def read_parameter_values(params_el, path, where):
    """``ssv:Parameters`` children -> list[ParameterValue] (shared by SSD inline and .ssv)."""
    out = []
    for p in params_el.findall(_q("ssv", "Parameter")):
        name = p.get("name")
        if not name:
            raise _err("Parameter without name", path, p, where)
        pwhere = f"Parameter '{name}'"
        typed = [c for c in p if c.tag.startswith("{" + NS["ssv"] + "}")]
        if len(typed) != 1:
            raise _err(f"Parameter '{name}' needs exactly one typed value element", path, p,
                       pwhere)
        t = typed[0]
        kind = t.tag.split("}")[1]
        raw = t.get("value")
        if raw is None:
            raise _err(f"Parameter '{name}' has no value", path, t, pwhere)
        try:
            if kind == "Real":
                value = float(raw)
                if not math.isfinite(value):
                    raise ValueError(raw)
            elif kind in ("Integer", "Enumeration"):
                value = int(raw) if kind == "Integer" else raw
            elif kind == "Boolean":
                if raw not in ("true", "false", "1", "0"):
                    raise ValueError(raw)
                value = raw in ("true", "1")
            elif kind == "String":
                value = raw
            else:
                raise _err(f"Parameter '{name}': unsupported type {kind}", path, t, pwhere)
        except ValueError:
            raise _err(f"Parameter '{name}': {raw!r} is not a valid {kind}"
                       + (" (must be finite)" if kind == "Real" else ""), path, t,
                       pwhere) from None
        out.append(ParameterValue(name, kind, value, t.get("unit"), line_of(p)))
    return out


def _bindings(el, path, where):
    out = []
    pbs = el.find(_q("ssd", "ParameterBindings"))
    if pbs is None:
        return out
    for pb in pbs.findall(_q("ssd", "ParameterBinding")):
        if pb.find(_q("ssd", "ParameterMapping")) is not None:
            raise _err("ParameterMapping is not supported", path, pb, where)
        src = pb.get("source")
        inline = None
        values = pb.find(_q("ssd", "ParameterValues"))
        if values is not None:
            ps = values.find(_q("ssv", "ParameterSet"))
            params = None if ps is None else ps.find(_q("ssv", "Parameters"))
            inline = [] if params is None else read_parameter_values(params, path, where)
        if src is None and inline is None:
            raise _err("ParameterBinding without source or ParameterValues", path, pb, where)
        out.append(ParameterBinding(src, pb.get("prefix", ""), inline, where, line_of(pb)))
    return out


def _annotations(el):
    # SSP 1.0 puts an element's annotations in ssd:Annotations holding ssc:Annotation items;
    # ssc:Annotations is accepted too (seen in other tools' files).
    ann = el.find(_q("ssd", "Annotations"))
    if ann is None:
        ann = el.find(_q("ssc", "Annotations"))
    if ann is None:
        return []
    return [(a.get("type"), a) for a in ann.findall(_q("ssc", "Annotation"))]


def read_ssd(path, display=None):
    """Parse a SystemStructure.ssd into an :class:`SSD`.

    Parameters
    ----------
    path : path-like
    display : str, optional
        Name of the file in messages (e.g. ``archive.ssp!SystemStructure.ssd``).

    Raises
    ------
    SSPError
        Malformed XML, forbidden constructs, missing required attributes, unsupported features
        (nested systems, non-FMU components, signal dictionaries), duplicate names. The
        message names the file, line and element.
    """
    path = Path(path)
    name = display or path
    root = parse_xml(path, name)
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise _err(f"root element is {root.tag!r}, expected ssd:SystemStructureDescription",
                   name, root)
    system = root.find(_q("ssd", "System"))
    if system is None:
        raise _err("no ssd:System element", name, root)
    sys_name = system.get("name", "")
    swhere = f"System '{sys_name}'"
    if system.find(_q("ssd", "SignalDictionaries")) is not None:
        raise _err("SignalDictionaries are not supported", name,
                   system.find(_q("ssd", "SignalDictionaries")), swhere)
    sys_conns = system.find(_q("ssd", "Connectors"))
    if sys_conns is not None and len(sys_conns):
        raise _err("system-level connectors are not supported (flat systems only)", name,
                   sys_conns, swhere)
    components = {}
    elements = system.find(_q("ssd", "Elements"))
    for el in ([] if elements is None else list(elements)):
        tag = el.tag.split("}")[1]
        cname = el.get("name")
        where = f"{tag} '{cname}'"
        if tag == "System":
            raise _err("nested systems are not supported", name, el, where)
        if tag != "Component":
            raise _err(f"element type {tag} is not supported", name, el, where)
        if not cname:
            raise _err("Component without name", name, el, tag)
        if cname in components:
            raise _err(f"duplicate component name '{cname}'", name, el, where)
        ctype = el.get("type", FMU_TYPE)
        if ctype != FMU_TYPE:
            raise _err(f"component type {ctype!r} is not supported (only FMUs)", name, el,
                       where)
        source = el.get("source")
        if not source:
            raise _err("Component without source", name, el, where)
        comp = Component(name=cname, source=source, type=ctype, line=line_of(el))
        cons = el.find(_q("ssd", "Connectors"))
        for c in ([] if cons is None else cons.findall(_q("ssd", "Connector"))):
            kname, kind = c.get("name"), c.get("kind")
            cwhere = f"Connector '{cname}.{kname}'"
            if not kname or not kind:
                raise _err("Connector needs name and kind", name, c, cwhere)
            if kname in comp.connectors:
                raise _err(f"duplicate connector '{kname}'", name, c, cwhere)
            typ = unit = None
            for t in CONNECTOR_TYPES:
                te = c.find(_q("ssc", t))
                if te is not None:
                    typ, unit = t, te.get("unit")
            comp.connectors[kname] = Connector(kname, kind, typ, unit, line_of(c))
        comp.parameter_bindings = _bindings(el, name, where)
        comp.annotations = _annotations(el)
        components[cname] = comp
    connections = []
    conns = system.find(_q("ssd", "Connections"))
    for c in ([] if conns is None else conns.findall(_q("ssd", "Connection"))):
        sc, ec = c.get("startConnector"), c.get("endConnector")
        con = Connection(c.get("startElement"), sc, c.get("endElement"), ec, line=line_of(c))
        where = f"Connection '{con.label}'"
        if not sc or not ec:
            raise _err("Connection needs startConnector and endConnector", name, c, where)
        if con.start_element is None or con.end_element is None:
            raise _err("connections to system connectors are not supported", name, c, where)
        con.suppress_unit_conversion = c.get("suppressUnitConversion", "false") == "true"
        lt = c.find(_q("ssc", "LinearTransformation"))
        if lt is not None:
            con.factor = _float(lt, "factor", 1.0, name, where)
            con.offset = _float(lt, "offset", 0.0, name, where)
        elif len([x for x in c if x.tag.startswith("{" + NS["ssc"] + "}")
                  and x.tag.endswith("Transformation")]):
            raise _err("only ssc:LinearTransformation is supported on connections", name, c,
                       where)
        connections.append(con)
    de = root.find(_q("ssd", "DefaultExperiment"))
    start = stop = None
    if de is not None:
        start = _float(de, "startTime", None, name, "DefaultExperiment")
        stop = _float(de, "stopTime", None, name, "DefaultExperiment")
    return SSD(path=path, name=root.get("name", ""), version=root.get("version", ""),
               system_name=sys_name, components=components, connections=connections,
               units=read_units(root.find(_q("ssd", "Units")), name),
               parameter_bindings=_bindings(system, name, swhere),
               start_time=start, stop_time=stop, annotations=_annotations(root))


# --------------------------------------------------------------------------- schema

_SCHEMAS = {}
EMPTY_CONTAINERS = (("ssd", "Connectors"), ("ssd", "Connections"), ("ssd", "Elements"),
                    ("ssd", "ParameterBindings"), ("ssd", "Units"), ("ssc", "Annotations"),
                    ("ssv", "Parameters"), ("ssv", "Units"))
SCHEMA_FILES = {"ssd": "SystemStructureDescription.xsd",
                "ssv": "SystemStructureParameterValues.xsd"}


def _schema(kind):
    """The SSP 1.0 XSD shipped with FMPy (parsed once per process)."""
    if kind not in _SCHEMAS:
        from lxml import etree
        import fmpy.ssp
        xsd = Path(fmpy.ssp.__file__).parent / "schema" / SCHEMA_FILES[kind]
        _SCHEMAS[kind] = etree.XMLSchema(etree.parse(str(xsd)))
    return _SCHEMAS[kind]


def schema_problems(path, kind="ssd"):
    """Problems of an SSD (``kind='ssd'``) or SSV (``'ssv'``) against the SSP 1.0 XSD.

    Returns a list of ``(line, message)``. The document is first parsed with defusedxml (a
    hostile file is refused before lxml sees it; that raises :class:`SSPError`); lxml then
    parses it without entity resolution or network access.
    """
    parse_xml(path)
    from lxml import etree
    schema = _schema(kind)
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False,
                             huge_tree=False)
    doc = etree.parse(str(path), parser)
    # tolerated deviation: empty container elements (the XSD wants >= 1 child) are written by
    # some tools for "none"; they carry no information, so they are dropped before checking
    for el in list(doc.iter(*[_q(p, t) for p, t in EMPTY_CONTAINERS])):
        if len(el) == 0 and not (el.text or "").strip() and el.getparent() is not None:
            el.getparent().remove(el)
    if schema.validate(doc):
        return []
    return [(e.line, e.message) for e in schema.error_log]


def check_schema(path, kind="ssd", display=None):
    """Raise :class:`SSPError` naming the first schema problem (file, line, message)."""
    problems = schema_problems(path, kind)
    if problems:
        line, msg = problems[0]
        more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
        raise SSPError(f"not valid against the SSP 1.0 schema: {msg}{more}",
                       file=display or path, line=line)


def validate_ssd(path):
    """Validate an SSD against the SSP 1.0 XSD shipped with FMPy; returns a list of problems
    (strings ``'line N: message'``; a file refused by the XML checks gives its error)."""
    try:
        return [f"line {line}: {msg}" for line, msg in schema_problems(Path(path), "ssd")]
    except SSPError as exc:
        return [str(exc)]
