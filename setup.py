"""Build the optional compiled kernels: the midpoint planner's (nav/_native.c) and the
likelihood field's (localization/_native.c).

``optional=True``: if no C compiler is available the install still succeeds and
nav and localization fall back to their pure NumPy/SciPy implementations (in the modules that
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
        ),
        Extension(   # the likelihood-field kernel (localization/field.py has its twin)
            "apfnav.localization._native",
            sources=["localization/_native.c"],
            extra_compile_args=["-O3", "-ffp-contract=off"],
            optional=True,
        ),
    ]
)
