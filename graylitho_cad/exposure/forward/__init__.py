"""The forward model: the relief a mask develops, tile by tile, and development that is not
local."""
