"""``python -m twistwalk.cli``: run the ``twistwalk`` command."""

import sys

from twistwalk.cli import main

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
