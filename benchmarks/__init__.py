"""Benchmarks and peer codes (not part of the installed package); see ``benchmarks/peers``."""
