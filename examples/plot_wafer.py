"""
A wafer: step and repeat
========================

A die recipe placed on every site of a wafer whose die lies wholly inside the usable circle
(diameter / 2 − exclusion). The die is written once as a cell and each row of sites as one
AREF of OASIS; the preview is the wafer map. Here a 10 mm wafer of 1 mm dies.
"""

import json
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
from PIL import Image

from graylitho_cad.cli import main

folder = Path(tempfile.mkdtemp())
(folder / "die.yaml").write_text("""\
canvas: {size: [1000, 1000], pixel: 2}
max_depth: 10
shapes:
  - type: lens_array
    at: [500, 500]
    lens: {diameter: 100, sag: 10}
    pitch: [110, 110]
    count: [8, 8]
""")
(folder / "wafer.yaml").write_text("""\
wafer:
  diameter: 10 mm
  die: die.yaml
  exclusion: 0.5 mm
""")
status = main(["render", str(folder / "wafer.yaml"), "-o", str(folder / "wafer.oas"),
               "--preview", str(folder / "wafer.png"), "-q"])
assert status == 0
sidecar = json.loads((folder / "wafer.oas.json").read_text())
sites = sidecar["sites"]["each"]
print(f"{len(sites)} sites; OASIS {(folder / 'wafer.oas').stat().st_size} bytes")

# %%
# The wafer map

fig, ax = plt.subplots(figsize=(6, 6), constrained_layout=True)
ax.imshow(Image.open(folder / "wafer.png"))
ax.set_axis_off()
plt.show()
