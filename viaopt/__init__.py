"""viaopt: cheaper or faster industrial-robot PTP motions by adding via-points.

The data flow (docs/architecture.md): ``krl`` reads a program, ``robot`` loads a robot model,
``planning`` turns motions into a trajectory like the controller does, ``energy`` turns
motor torques and speeds into grid power and energy, ``optimize`` chooses via-points, and
``krl`` writes the program back.  SI units inside (rad, s, N·m, W, J); degrees and percent
only at the edges.
"""

import sys as _sys

from ._threads import pin_blas_threads as _pin_blas_threads
from ._threads import pin_thread_variables as _pin_thread_variables

# one BLAS thread (viaopt._threads says why): the variables for the libraries still to be loaded, before
# any import of NumPy that goes through viaopt, and the libraries a caller had loaded before us
_pin_thread_variables()
if "numpy" in _sys.modules:
    _pin_blas_threads()

__version__ = "0.1.0"
