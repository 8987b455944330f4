"""Benchmarks of mpcgraph (not tests): ``python -m benchmarks`` or ``make bench``."""
