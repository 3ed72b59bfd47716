"""Benchmarks behind ``stereonav bench``: each module exposes ``run(quick) -> dict`` and ``format_table(dict) -> str``."""
