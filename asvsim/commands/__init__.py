"""Sub-commands of the ``asvsim`` CLI.

Each module in this package defines one sub-command with two functions::

    def add_parser(subparsers) -> argparse.ArgumentParser   # declare name, help and options
    def run(args) -> int                                     # do it; return the exit status

The CLI discovers every module here, so adding a command is adding a file.
"""
