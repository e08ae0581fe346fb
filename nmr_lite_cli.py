"""The ``nmr-lite`` console script: Ctrl-C from its first moment gives one line and exit status 130.

Importing nmr_lite (torch above all) takes seconds, and an interrupt during
those imports would end in Python's traceback. This launcher lies outside the
package, so that nothing is imported before its handler: an interrupt while
the package loads prints one line and exits with status 130 (nothing has been
written yet); from then on :func:`nmr_lite.cli.main` answers an interrupt with
its own line and status 130. ``python -m nmr_lite_cli`` runs the same program.
"""

import os
import signal
import sys

INTERRUPTED = "nmr-lite: interrupted while starting; nothing was written"


def _interrupted_while_starting(signum, frame):
    """SIGINT before :func:`nmr_lite.cli.main` runs: one line, status 130, no traceback."""
    print(INTERRUPTED, file=sys.stderr, flush=True)
    os._exit(130)


_host_handler = signal.signal(signal.SIGINT, _interrupted_while_starting)

from nmr_lite.cli import main  # noqa: E402  (after the handler: this import takes seconds)

signal.signal(signal.SIGINT, _host_handler)  # main() answers Ctrl-C from here on

if __name__ == "__main__":
    sys.exit(main())
