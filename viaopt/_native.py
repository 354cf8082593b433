"""viaopt's compiled inner loops (``viaopt/_kernels.c``: the planner's, the counterbalance's and the grid
energy's), or None where they were not built (no C compiler at install) or are switched off
(``VIAOPT_KERNELS=0`` in the environment): every user then runs its NumPy twin.  A module of its own
at the top of the package, so that the robot, planning and energy packages share it without importing
each other."""

import os

try:
    from . import _kernels as kernels
except ImportError:  # pragma: no cover - a build without a C compiler
    kernels = None

if os.environ.get("VIAOPT_KERNELS", "1") == "0":
    kernels = None
