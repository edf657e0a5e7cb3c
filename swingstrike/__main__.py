"""``python -m swingstrike`` is the ``swingstrike`` command."""

import sys

from swingstrike.tools.cli import main

sys.exit(main())
