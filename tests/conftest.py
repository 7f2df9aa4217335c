"""Test-wide settings: a private tessellation cache, so tests neither read nor fill the user's."""

import os
import tempfile

os.environ["GRAYLITHO_CACHE"] = tempfile.mkdtemp(prefix="graylitho-test-cache-")
