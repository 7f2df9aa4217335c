"""
A measured scan compared with the design
========================================

A profilometer line scan is aligned with the design along the scanned line (a shift), levelled
on the untouched resist beside the structures (offset and tilt), and its residual reported per
segment. Here a stand-in for the lab: the
relief the mask is predicted to develop under a 1.5 µm blur, 0.3 µm too deep everywhere it was
exposed, shifted by 2 µm, tilted, with 20 nm of noise, as a two-column text export.
"""

import json
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import tifffile

from graylitho_cad.cli import main

folder = Path(tempfile.mkdtemp())
recipe = folder / "stairs.yaml"
recipe.write_text("""\
canvas: {size: [160, 60], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: illustrative-thick-positive
psf: gaussian 1.5 um
shapes:
  - {type: stairs, at: [80, 30], size: [120, 40], height: 12, steps: 4}
""")
assert main(["render", str(recipe), "-o", str(folder / "stairs.tif"),
             "--predicted", str(folder / "predicted.tif"), "-q"]) == 0

predicted = tifffile.imread(folder / "predicted.tif")[60]
x = (np.arange(predicted.size) + 0.5) * 0.5
rng = np.random.default_rng(0)
deeper = np.where(predicted > 0.05, 0.3, 0.0)
scan_x = x + 2.0                                   # the scan starts 2 µm later
scan_z = -(predicted + deeper) + 1e-3 * scan_x + rng.normal(0, 0.02, x.size)
np.savetxt(folder / "scan.txt", np.column_stack([scan_x, scan_z])[:-8], fmt="%.4f")

assert main(["compare", str(folder / "scan.txt"), "--x-unit", "um", "--z-unit", "um",
             "--design", str(recipe), "--line", "0,30,160,30", "--skip-edge", "2",
             "-o", str(folder / "report.json"), "-q"]) == 0
report = json.loads((folder / "report.json").read_text())
print(f"shift {report['shift']} µm, tilt {report['tilt']:.2e}, RMS {report['rms']} µm, "
      f"mean error off the top {report['mean_error']} µm")
# The residual is a depth error (measured − expected depth, too deep is positive): the relief
# made 0.3 µm too deep reads about +0.3 µm off the top.
for segment in report["segments"]:
    print(f"  {segment['name']:>8}: RMS {segment['rms']:.3f} µm")

# %%
# The scan against the design
# ---------------------------

profile = report["profile"]
fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
axes[0].plot(profile["u"], profile["expected_depth"], "k", label="design")
axes[0].plot(profile["u"], profile["depth"], ".", markersize=2, label="scan (aligned)")
axes[0].invert_yaxis()
axes[0].set(ylabel="depth (µm)")
axes[0].legend()
axes[1].plot(profile["u"], profile["residual"], ".", markersize=2)
axes[1].set(xlabel="position along the line (µm)", ylabel="depth error (µm, too deep is +)")
plt.show()
