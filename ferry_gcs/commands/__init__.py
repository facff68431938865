"""One module per ``ferry-gcs`` subcommand: ``HELP``, ``add_arguments(parser)``, ``main(args)``."""
