"""``python -m rovpilot`` is the same as the ``rovpilot`` command."""

import sys

from rovpilot.cli import main

sys.exit(main())
