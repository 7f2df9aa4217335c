"""Writing masks, depth maps, previews and sidecars to disk."""
