"""Parameter sweeps and Monte Carlo campaigns: many runs of one scenario on dask.distributed.

``load_sweep`` (``sweep_file``: the TOML format, ``axes``: values, crossed or
zipped) resolves every run before anything runs; ``run_sweep``
(``execution``) runs them, one task per run (``run_task``), and writes the
summary (``summary``).
"""

from .execution import SweepOutcome, run_sweep
from .sweep_file import Sweep, load_sweep

__all__ = ["Sweep", "SweepOutcome", "load_sweep", "run_sweep"]
