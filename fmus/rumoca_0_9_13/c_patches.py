"""Text patches of rumoca 0.9.13's generated C, each checked to have applied.

A patch is a pattern that must occur exactly ``count`` times in rumoca's C
text and its replacement. When rumoca's text differs (another version, a
construct that generates other code) the pattern does not match and the
patch raises BuildError naming itself and its pattern, instead of silently
leaving the code as it was.
"""

from __future__ import annotations

import dataclasses

from ..build_error import BuildError


@dataclasses.dataclass(frozen=True)
class CPatch:
    """Replace ``pattern`` (which must occur ``count`` times) by ``replacement``."""

    name: str
    pattern: str
    replacement: str
    count: int = 1

    def apply(self, c_source: str, where: str) -> str:
        found = c_source.count(self.pattern)
        if found != self.count:
            raise BuildError(f"{where}: C patch '{self.name}' did not apply: its pattern occurs "
                             f"{found} times in rumoca's C code, expected {self.count}; "
                             f"pattern: {self.pattern!r}")
        return c_source.replace(self.pattern, self.replacement)


_OUTPUT_PASS = ("    /* Re-compute algebraics after derivatives (resolves derivative aliases) */\n"
                "    compute_algebraics(m);\n\n"
                "    /* Outputs may depend on algebraics, including array-valued function projections. */\n"
                "    compute_outputs(m);\n")

STAGE_SKIPS_OUTPUTS = CPatch(
    "stage-skips-outputs", _OUTPUT_PASS,
    "    if (!cosim_stage_only) {\n" + _OUTPUT_PASS + "    }\n")
"""rumoca's compute_derivatives ends with an algebraic pass and the outputs; the RK4
stages k2..k4 need neither (the runtime sets ``cosim_stage_only`` for them), which
saves about a third of an evaluation."""

PATCHES = (STAGE_SKIPS_OUTPUTS,)
"""The patches applied to every model's C code, in order."""


def patch_c_source(c_source: str, where: str) -> str:
    """rumoca's C code with every patch of ``PATCHES`` applied (BuildError if one does not)."""
    for patch in PATCHES:
        c_source = patch.apply(c_source, where)
    return c_source

RENAMED_ENTRY_POINTS = (
    "fmi2Instantiate", "fmi2FreeInstance", "fmi2Reset", "fmi2GetReal", "fmi2SetReal",
    "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2DoStep",
    "fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
)
"""rumoca entry points that the runtime replaces or calls as ``rumoca_<name>``: the
generated ``<Model>_fmu.c`` renames them around the ``#include`` of rumoca's C file."""
