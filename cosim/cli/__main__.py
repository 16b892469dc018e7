"""``python -m cosim.cli``: the command line, as the spawned controller process starts it."""

import sys

from . import main

sys.exit(main())
