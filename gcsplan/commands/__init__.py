"""One module per ``gcsplan`` subcommand: ``register(subparsers)`` and ``run(args) -> int``.

``register`` only declares arguments (no heavy imports, so ``--help`` is fast);
``run`` imports what it needs and calls library functions. ``run`` is attached
with ``parser.set_defaults(run=run)``.
"""
