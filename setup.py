"""Build of the compiled kernels (jamanalysis._native); everything else is in pyproject.toml.

The extension is optional: without a C compiler the package installs without it and the
analysis falls back to its pure-Python paths (scipy's k-d tree, numpy rattler removal).
"""

from setuptools import Extension, setup

setup(ext_modules=[Extension("jamanalysis._native", ["jamanalysis/_native.c"],
                             extra_compile_args=["-O3"], optional=True)])
