"""``uvg-ros``: the command line. ``main`` holds the parser and the subcommands."""
