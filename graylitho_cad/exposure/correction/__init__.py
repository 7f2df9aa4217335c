"""Proximity correction: the levels whose blurred, developed relief is closest to the design."""
