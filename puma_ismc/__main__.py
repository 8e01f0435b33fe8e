"""``python -m puma_ismc``: the ``puma-ismc`` command (see :mod:`puma_ismc.cli`)."""

import sys

from puma_ismc.cli import main

if __name__ == "__main__":
    sys.exit(main())
