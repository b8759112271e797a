"""``python -m soarobot``: the command line (:func:`soarobot.cli.main`), for an environment without the script."""

import sys

from .cli import main

sys.exit(main())
