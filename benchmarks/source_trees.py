"""Source trees as an installed package runs them: with their modules compiled to bytecode.

``pip install`` writes each module's bytecode next to it; a source tree run through
``PYTHONPATH`` with ``PYTHONDONTWRITEBYTECODE`` set (or never run before) compiles every module
it imports from source on every start, which costs a cold process about 0.1 s that no user of
an installed package pays. The benchmarks that time whole processes compile the trees first.
"""

from __future__ import annotations

import compileall
from pathlib import Path


def compiled(src: Path) -> Path:
    """Compile the package of source tree ``src`` to bytecode (``__pycache__``, as pip does);
    returns ``src``."""
    if not compileall.compile_dir(str(Path(src) / "graylitho_cad"), quiet=1):
        raise SystemExit(f"{src}: the package does not compile")
    return src
