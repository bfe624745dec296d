"""``python -m cosil``: the same as ``cosil``."""

import sys

from cosil.cli import main

sys.exit(main())
