"""The map grid's resolution, the one definition (the standard library only: the input checks and
the configuration tree read it before jax loads)."""

CELL_M = 0.05           # metres per cell
