"""``python -m cranefmu``: the ``cranefmu`` command line."""

import sys

from .cli import main

sys.exit(main())
