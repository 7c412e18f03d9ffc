"""fomav.commands: one module per CLI command, each with ``register(subparsers)``."""
