"""The planner's compiled kernels (``viaopt/planning/_kernels.c``), or None where they were not built
(no C compiler at install) or are switched off (``VIAOPT_KERNELS=0`` in the environment): every user
then runs its NumPy twin."""

import os

try:
    from . import _kernels as kernels
except ImportError:  # pragma: no cover - a build without a C compiler
    kernels = None

if os.environ.get("VIAOPT_KERNELS", "1") == "0":
    kernels = None
