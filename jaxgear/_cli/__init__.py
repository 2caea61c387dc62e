"""The `jaxgear` command line (a leaf of the package)."""
