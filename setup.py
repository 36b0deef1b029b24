"""Build the C core of the FF task planner (tamprl/task/_ffcore.c).

Everything else about the package lives in pyproject.toml; this file exists only because
a C extension needs an ``ext_modules`` entry. Why C: see tamprl/task/ff.py.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "tamprl.task._ffcore",
            sources=["tamprl/task/_ffcore.c"],
            extra_compile_args=["-O2", "-std=c99"],
        )
    ]
)
