"""Sub-commands of the ``gacar`` CLI; each module has ``register(subparsers)``."""
