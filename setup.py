"""Builds the optional compiled step loop; everything else is in pyproject.toml."""
from setuptools import Extension, setup

setup(ext_modules=[Extension("dipbalance._kernel", ["src/dipbalance/_kernel.c"],
                             extra_compile_args=["-O3", "-ffp-contract=off"], optional=True)])
