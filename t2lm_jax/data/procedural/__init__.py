"""Procedural motion for the starter corpus (see `body` for the building blocks)."""
