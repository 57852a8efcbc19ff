"""Simulation side: ship-motion generators, lumped-mass cable and towed body, the sim node."""
