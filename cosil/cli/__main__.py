"""``python -m cosil.cli``: the same as ``cosil``. Inside a folder you did not make, type
``cosil`` (or ``python -P -m cosil.cli``): ``python -m`` looks in the current folder first."""

import sys

from cosil.cli import main

sys.exit(main())
