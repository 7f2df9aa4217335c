"""Top-view rasterization: the scene's height map at pixel centres (a numba z-buffer), windows
and tiles of the canvas, and the workers that render them."""
