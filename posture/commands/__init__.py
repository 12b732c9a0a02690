"""One module per ``posture`` subcommand: ``add_arguments(parser)`` and ``run(args) -> int``."""
