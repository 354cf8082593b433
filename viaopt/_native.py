"""viaopt's compiled inner loops (``viaopt/_kernels.c``: the planner's, the counterbalance's and the grid
energy's), or None where they were not built (no C compiler at install) or are switched off
(``VIAOPT_KERNELS=0`` in the environment): every user then runs its NumPy twin.  A module of its own
at the top of the package, so that the robot, planning and energy packages share it without importing
each other.  ``absent`` says why ``kernels`` is None (None where it is not), for the tests that skip."""

import os

absent: str | None = None
try:
    from . import _kernels as kernels
except ImportError as exc:  # pragma: no cover - a build without a C compiler
    kernels = None
    absent = f"viaopt._kernels is not built (no C compiler at install?): {exc}"

if os.environ.get("VIAOPT_KERNELS", "1") == "0":
    kernels = None
    absent = "viaopt._kernels is switched off (VIAOPT_KERNELS=0)"
