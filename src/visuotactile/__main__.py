"""``python -m visuotactile``: the command line, for an environment whose scripts are not on PATH."""
import sys

from .cli import main

sys.exit(main())
