"""``python -m spindle_sim.cli``: the ``spindle-sim`` command line."""

from . import main

raise SystemExit(main())
