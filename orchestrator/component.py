"""What a component of the system can do, independent of how it is implemented.

Every component the master steps (an FMI 2.0 or 3.0 co-simulation FMU, a Model Exchange FMU
that the master integrates itself, a component running in a child process) is one object with
the protocol of :class:`orchestrator.fmu_instance.FMUInstance`. Its :class:`Capabilities` are
known from the model description before anything is loaded (the checked system's
``ComponentModel.capabilities``) and are carried by the instance too (``capabilities``). The
algorithms ask these capabilities; they never branch on the FMI version or the interface kind.
"""

import dataclasses

# interface kinds, as named in messages and in the run manifest
FMI2_CS = "fmi2-cs"
FMI3_CS = "fmi3-cs"
FMI2_ME = "fmi2-me"
FMI3_ME = "fmi3-me"
KINDS = (FMI2_CS, FMI3_CS, FMI2_ME, FMI3_ME)


@dataclasses.dataclass(frozen=True)
class Capabilities:
    """What the algorithms may ask of a component.

    kind : str
        One of :data:`KINDS`, for messages and the manifest only.
    rollback : bool
        Its state can be saved and restored (FMI ``canGetAndSetFMUstate``; for Model Exchange
        the FMU state plus the integrator's). Error control and iterative coupling need it.
    variable_step : bool
        It accepts a communication step that changes from step to step.
    interpolates_inputs : bool
        It can take input derivatives (FMI 2.0 ``canInterpolateInputs``); the master sends
        none today, so this is informational.
    early_return : bool
        It may end a step before the requested communication point (FMI 3.0 early return).
    c_entry_points : bool
        Its ``c_*`` entry points are C functions with the FMI 2.0 signatures, so the C
        kernels may call them directly; otherwise the Python loop steps it.
    """
    kind: str
    rollback: bool
    variable_step: bool = True
    interpolates_inputs: bool = False
    early_return: bool = False
    c_entry_points: bool = True

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown component kind {self.kind!r} (one of {', '.join(KINDS)})")
