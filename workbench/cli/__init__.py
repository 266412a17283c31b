"""The ``workbench`` command line: thin shells over the library's functions.

Each capability has a module here with ``add_parser(subparsers)`` and
``run(args) -> int``; :mod:`workbench.cli.main` collects them.
"""
