"""``python -m asvsim`` runs the CLI."""

import sys

from asvsim.cli import main

sys.exit(main())
