"""The scene: solids built once and tessellated at an absolute tolerance, placed as instances,
booleans evaluated exactly with manifold3d, and the on-disk cache of tessellations."""
