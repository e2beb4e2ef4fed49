"""The foundation every layer may use: the body table (:mod:`.coordinates`), the named channels
derived from it, what an engine returns (:mod:`.results`), the one numba entry point and how a
process ends. Imports nothing of mbsrail but :mod:`mbsrail.errors`."""
