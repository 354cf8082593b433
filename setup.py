"""The one thing pyproject.toml does not declare: the planner's compiled inner loops.

``viaopt/_kernels.c`` (C, CPython's buffer protocol, no NumPy headers), built without
floating-point contraction so that its sums round as NumPy's do.  Optional: where no C compiler is
found the install goes on and the planner runs the NumPy code beside each call (slower, the same
plans; ``docs/model.md``).
"""

from setuptools import Extension, setup

setup(ext_modules=[Extension("viaopt._kernels", sources=["viaopt/_kernels.c"],
                             extra_compile_args=["-O3", "-ffp-contract=off"], optional=True)])
