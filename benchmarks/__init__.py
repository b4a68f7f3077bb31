"""Benchmarks, ``python -m benchmarks.NAME``: each prints its figures and a peer measured in the same run.

Not part of the wheel: they need the test extras (networkx).
"""
