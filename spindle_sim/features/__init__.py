"""The user-facing features, one folder each: ``compute`` (no argparse, no matplotlib), ``cli``
(the subcommands) and ``plots`` (matplotlib) side by side."""
