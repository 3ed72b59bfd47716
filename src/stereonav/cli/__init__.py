"""Thin command-line entry points. Each subcommand lives in its own module with
``configure(parser)`` (arguments only, no heavy imports) and ``run(args) -> int``."""
