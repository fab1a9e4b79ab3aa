"""``python -m asvsim`` runs the CLI.

An interruption while the interpreter is still importing (before :func:`asvsim.cli.main` can
catch it) ends as one would expect of a command: one line on stderr and exit status 130.
"""

import sys

try:
    from asvsim.cli import main
except KeyboardInterrupt:  # pragma: no cover - timing-dependent
    print("asvsim: interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
