"""Test-wide settings: a private tessellation cache, so tests neither read nor fill the user's;
and subprocesses that import what the tests import.

Run as ``python3 -P -m pytest``, the tests import the installed package, not the checkout; the
commands they start as ``python -m graylitho_cad.cli`` inherit that through ``PYTHONSAFEPATH``
(otherwise a child started in the checkout would import its source folder).
"""

import os
import sys
import tempfile

os.environ["GRAYLITHO_CACHE"] = tempfile.mkdtemp(prefix="graylitho-test-cache-")
if sys.flags.safe_path:
    os.environ["PYTHONSAFEPATH"] = "1"
