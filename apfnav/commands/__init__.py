"""CLI subcommands: each module has ``add_parser(subparsers)``; the parser it adds
sets ``func`` to a callable taking the parsed args and returning an exit code."""
