"""The package version (one place: mbsrail, the scene provenance and the command kit read it)."""
__version__ = "0.1.0"
