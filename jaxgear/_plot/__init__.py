"""Figures (matplotlib; a leaf of the package, re-exported by `jaxgear.plot`)."""
