"""Numba kernels; each has a plain NumPy reference twin elsewhere in the package, tested equal."""
