"""Generic FMI 2.0 co-simulation master for systems described by an SSP/SSD.

Knows nothing of Newt: it loads an SSD (a ``.ssp`` archive, a folder or a bare ``.ssd``), checks
it and every FMU before loading anything, instantiates the FMUs with FMPy and steps them, either
at a fixed macro step (Jacobi or Gauss-Seidel, extrapolated inputs, a communication step per
component, optional C step kernel) or with error-controlled variable macro steps (rollback,
iterative coupling with Anderson acceleration, optional C kernel), and records the run folder
(CSV, MAT, manifest). docs/orchestrator.md describes it module by module.

Public API: :func:`simulate` and its :class:`Settings`, :class:`Observer` (what every algorithm
reports to), :func:`check_system`, :class:`SimulationResult`,
:class:`ExtractionCache` (reuse extracted archives across runs, for sweeps),
:class:`RunCache` (also the checked system and the loaded, reset FMU instances),
:func:`validate_ssd`, :func:`read_ssv` / :func:`write_ssv`, and the errors in
:mod:`orchestrator.errors`.
"""

__version__ = "0.1.0"

from .cache import ExtractionCache
from .errors import (
    ComponentCrashError,
    ConnectionError_,
    FMUError,
    InitialisationError,
    OrchestratorError,
    OutputError,
    ParameterError,
    SimulationError,
    SimulationInterrupted,
    SSPError,
    UnsafeArchiveError,
)
from .observers import Observer
from .reuse import RunCache
from .schema import validate_ssd
from .settings import Settings
from .simulation import SimulationResult, check_system, simulate
from .ssd import read_ssd
from .ssp import open_ssp
from .ssv import read_ssv, write_ssv

__all__ = ["simulate", "Settings", "Observer", "check_system", "SimulationResult",
           "ExtractionCache", "RunCache", "validate_ssd", "open_ssp", "read_ssd", "read_ssv",
           "write_ssv", "OrchestratorError", "SSPError",
           "UnsafeArchiveError", "ConnectionError_", "ParameterError", "FMUError",
           "SimulationError", "SimulationInterrupted", "InitialisationError", "OutputError",
           "ComponentCrashError"]
