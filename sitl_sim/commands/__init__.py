"""One module per ``ferry-sitl`` subcommand: ``HELP``, ``add_arguments(parser)``, ``main(args)``."""
