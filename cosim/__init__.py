"""Co-simulation of the rover plant FMU and its chassis controller: the core (``cosim.core``),
the rover specifics (``cosim.rover``), the analysis of runs (``cosim.analysis``) and the
command line (``cosim.cli``)."""
