"""Validated descriptions of what to make: the canvas and its pixel grid, recipes, sweep plans
(parameter grids and layout options) and the labels drawn on chips. Nothing here builds a solid
or touches a pixel."""
