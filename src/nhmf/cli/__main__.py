"""``python -m nhmf.cli``."""

import sys

from . import main

sys.exit(main())
