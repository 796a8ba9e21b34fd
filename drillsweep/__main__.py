"""python -m drillsweep (and the ``drillsweep`` script)."""

import gc
import sys

from .cli import main


def run() -> None:
    """main(), then exit. The objects alive now (numba's typing and target registries, some
    hundreds of thousands once the kernel is loaded) are frozen first: the interpreter's last
    garbage collections would otherwise walk them all for about 0.3 s of every command's wall
    time. Files are closed by then (results writers explicitly, HDF5's own exit handler for
    anything else), and atexit handlers still run."""
    code = main()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    run()
