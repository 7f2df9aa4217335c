"""The pipeline: a recipe or a sweep through every stage, to the files a machine takes.

:mod:`.render_recipe` renders a recipe (in memory, or tile by tile into a BigTIFF) and writes the
mask, depth map, preview and sidecar; :mod:`.plan_sweep` lays out a sweep's cells and checks them;
:mod:`.render_sweep` renders and writes the chip. :mod:`.halftone_outputs`,
:mod:`.machine_outputs` and :mod:`.wafer` render a binary photomask (``render_halftone``), a
mask for a machine in exposure fields (``render_fields``) and a wafer of dies
(``render_wafer``); :mod:`.results` types what they report.
"""

from .render_recipe import (
                            Rendering,
                            check_outputs,
                            prepare,
                            render,
                            render_prepared,
                            render_tiled,
                            sidecar_path,
                            streams,
                            write_outputs,
)

__all__ = ["Rendering", "check_outputs", "prepare", "render", "render_prepared", "render_tiled",
           "sidecar_path", "streams", "write_outputs"]
