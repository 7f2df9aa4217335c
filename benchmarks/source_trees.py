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


def render_seconds(src: Path, recipe: Path, out: Path, cache: Path | None = None) -> float:
    """Seconds of one whole ``graylitho render RECIPE -o OUT -q --force`` process of tree
    ``src`` (its tessellation cache ``cache`` when given, else the user's)."""
    import os
    import subprocess
    import sys
    import time

    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1"}
    if cache is not None:
        env["GRAYLITHO_CACHE"] = str(cache)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "render", str(recipe),
                           "-o", str(out), "-q", "--force"], env=env, capture_output=True,
                          text=True, cwd=out.parent)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"render of {recipe.name} failed: {done.stderr.strip()}")
    return elapsed
