"""The version of oddmem (one place: the package and every run file's `oddmem_version`)."""
__version__ = "0.2.0"
