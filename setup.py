"""Build the optional compiled kernels of the midpoint planner (nav/_native.c).

``optional=True``: if no C compiler is available the install still succeeds and
nav falls back to its pure NumPy/SciPy implementations (in the modules that
use the kernels). ``-ffp-contract=off``: no fused multiply-add, so the smoothing
kernel rounds exactly like its Python twin.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "apfnav.nav._native",
            sources=["nav/_native.c"],
            extra_compile_args=["-O3", "-ffp-contract=off"],
            optional=True,
        )
    ]
)
