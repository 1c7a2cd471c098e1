"""Sub-commands of ``swarmpaint``: one module each, with ``register(subparsers)``."""
