"""The package version: one place, read by the package root, the sidecars and the build."""

__version__ = "0.1.0"
