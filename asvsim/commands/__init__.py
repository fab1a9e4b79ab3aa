"""Sub-commands of the ``asvsim`` CLI.

Each module in this package defines one sub-command with two functions::

    def add_parser(subparsers) -> argparse.ArgumentParser   # declare name, help and options
    def run(args) -> int                                     # do it; return the exit status

The CLI discovers every module here, so adding a command is adding a file. Because every
invocation imports every command module, a module here imports only the standard library at
its top; whatever ``run`` needs (numpy, the simulator, xarray...) is imported inside ``run``.
A test holds this line, so a mistyped scenario is reported in a fraction of a second.
"""
