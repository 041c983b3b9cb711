"""Benchmarks behind `huauv bench NAME`: each module has run(**options) -> dict of figures."""
