"""Builds the compiled loops (required: there is no pure-Python path); everything else is in pyproject.toml.

A machine without a C compiler fails here, at install time, with the compiler's error.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "dipbalance.core._kernel",
            ["src/dipbalance/core/_kernel.c"],
            extra_compile_args=["-O3", "-ffp-contract=off", "-Wno-psabi"],
            optional=False,
        )
    ]
)
