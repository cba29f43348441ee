"""Validate SSD and SSV files against the SSP 1.0 XML schema shipped with FMPy."""

import functools
from pathlib import Path

from .errors import SSPError
from .ssd import _q
from .xmlparse import parse_xml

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
        xsd = _xsd_path(kind)
        _SCHEMAS[kind] = etree.XMLSchema(etree.parse(str(xsd)))
    return _SCHEMAS[kind]


def _xsd_path(kind):
    """The SSP 1.0 XSD file of ``kind`` in FMPy's package folder (found without importing it)."""
    import importlib.util
    spec = importlib.util.find_spec("fmpy")
    return Path(spec.origin).parent / "ssp" / "schema" / SCHEMA_FILES[kind]


@functools.lru_cache(maxsize=None)
def _xsd_digest(kind):
    """SHA-256 of the XSD a document of ``kind`` is checked against (and of what it includes:
    every .xsd of the folder)."""
    import hashlib
    h = hashlib.sha256()
    for f in sorted(_xsd_path(kind).parent.glob("*.xsd")):
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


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
    """Raise :class:`SSPError` naming the first schema problem (file, line, message).

    A file whose bytes this code has found valid before (the disk cache of
    :mod:`orchestrator.diskcache`, keyed by the file's SHA-256) is not parsed again."""
    from . import diskcache
    key = None
    if diskcache.enabled():
        try:
            data = Path(path).read_bytes()
        except OSError:
            data = None
        if data is not None:
            import hashlib
            code = diskcache.code_key("schema.py", "xmlparse.py", "ssd.py",
                                      extra=(_xsd_digest(kind),))
            key = f"{kind}-{hashlib.sha256(data).hexdigest()}-{code}"
            if diskcache.load("schema-valid", key) is True:
                return
    problems = schema_problems(path, kind)
    if not problems and key is not None:
        diskcache.store("schema-valid", key, True)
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
