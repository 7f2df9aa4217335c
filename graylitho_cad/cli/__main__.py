"""``python -m graylitho_cad.cli``: the same as the ``graylitho`` command."""

import sys

from . import main

sys.exit(main())
