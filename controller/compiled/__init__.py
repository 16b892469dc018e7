"""Compiled (numba) per-tick steppers of the chassis controllers.

``atc2_kernel.Atc2Kernel`` and ``icr_kernel.IcrKernel`` reproduce
``Atc2Controller.step`` / ``IcrController.step`` and their ``diagnostic_values()``
to rounding (tests/test_compiled_*.py hold them to 1e-12 of each signal's range);
the numpy modules stay the reference and the definition of every equation.
"""
