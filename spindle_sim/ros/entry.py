"""Console-script entry points that are quiet about a stop signal from their first moment.

A SIGINT or SIGTERM while a program is still importing rclpy, numba and the model would
otherwise end it with a KeyboardInterrupt traceback (or a silent -15). Until the program's own
handling takes over, these handlers make such a stop a plain exit 0: the node and the replay
stop when asked. (``spindle-sim`` keeps Python's default: Ctrl-C ends a command.)
"""

import faulthandler
import signal
import sys


def _quiet(code_for):
    from .. import one_blas_thread
    one_blas_thread()             # before numpy: the same linear algebra as ``spindle-sim``
    # a hung process can be asked where it is: kill -USR1 PID prints every thread's stack
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    def handler(signum, frame):
        raise SystemExit(code_for(signum))
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, handler)


def node() -> int:
    """``spindle_node``: exit 0 on SIGINT / SIGTERM at any moment."""
    _quiet(lambda signum: 0)
    from .node import main
    return main()


def replay() -> int:
    """``spindle_replay``."""
    _quiet(lambda signum: 0)
    from .replay import main
    return main()


if __name__ == '__main__':
    sys.exit(node())
