"""Arrays of many members: numpy stamps them member by member in a new process (numba would
cost more to load than it saves), the compiled kernel once numba is loaded, to the same bytes."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import tifffile

from graylitho_cad.raster import zbuffer

RECIPE = textwrap.dedent("""\
    canvas: {size: [204, 180], pixel: 0.5}
    max_depth: 10
    polarity: mold
    shapes:
      - {type: array, of: {type: hemisphere, radius: 1.1}, pitch: [2.5, 2.5], count: [80, 70],
         at: [102.1, 89.9]}
    """)

PROBE = ("import sys; from graylitho_cad.cli import main; status = main(sys.argv[1:]); "
         "print(sorted(m for m in ('build123d', 'numba', 'OCP', 'manifold3d') "
         "if m in sys.modules)); sys.exit(status)")


def test_thousands_of_members_render_without_numba_and_as_the_compiled_stamp(tmp_path):
    assert zbuffer.STAMP_MEMBERS_LOADED <= 80 * 70 < zbuffer.STAMP_MEMBERS
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    fresh = tmp_path / "fresh.tif"
    done = subprocess.run([sys.executable, "-c", PROBE, "render", str(recipe), "-o", str(fresh),
                           "-q"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"  # 5600 hemispheres, and numba never loaded

    import graylitho_cad.raster.kernels  # noqa: F401 (numba loaded: the compiled stamp)
    from graylitho_cad.cli import main

    assert zbuffer.stamped(80 * 70)
    warm = tmp_path / "warm.tif"
    assert main(["render", str(recipe), "-o", str(warm), "-q"]) == 0
    mask = tifffile.imread(warm)
    assert np.array_equal(tifffile.imread(fresh), mask)
    # Centres at x = 3.35 + 2.5 i and y = 3.65 + 2.5 j µm, pixel centres at 0.25 + 0.5 k and
    # 179.75 − 0.5 k: the nearest is 0.1 µm off in x and in y, sqrt(1.1² − 2 · 0.1²) µm up
    # the hemisphere (mold: depth = height, 255 levels over 10 µm).
    top = np.sqrt(1.1**2 - 2 * 0.1**2)
    assert int(mask.max()) == int(np.floor(255 * top / 10 + 0.5))
    assert np.count_nonzero(mask == mask.max()) == 80 * 70  # one such pixel per member
