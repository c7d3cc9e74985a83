"""cranefmu: gain-scheduled IDA-PBC trajectory control of an overhead crane as FMI 2.0 FMUs.

The package is bundled into every FMU under a build-specific name (see
:mod:`cranefmu.build`), so modules inside it import each other relatively and this
file stays free of heavy imports: an FMU needs only Python 3 and numpy.
"""

__version__ = "0.1.0"
