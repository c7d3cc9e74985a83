"""``python -m cranefmu.cli``: the same as ``python -m cranefmu``."""

import sys

from . import main

sys.exit(main())
