"""The ``rlscape`` command, as the wheel installs it: the console script ``rlscape`` (and
``python -m rlscape``) runs the Rust command line in this process (``_rlscape.cli``), the same
code as the ``rlscape`` binary that ``cargo install --path crates/cli`` builds, with the same
arguments, output and exit codes.
"""

import os
import shutil
import signal
import sys
from pathlib import Path


def _command_path():
    """The absolute path of the ``rlscape`` command this process runs as, or None: the console
    script itself (``sys.argv[0]``), else, under ``python -m rlscape``, the console script beside
    this interpreter or the one on the PATH."""
    argv0 = Path(sys.argv[0]).resolve() if sys.argv and sys.argv[0] else None
    candidates = [argv0, Path(sys.executable).parent / "rlscape", shutil.which("rlscape")]
    for c in candidates:
        if c is None:
            continue
        c = Path(c)
        if c.is_file() and os.access(c, os.X_OK) and c.suffix != ".py":
            return str(c.resolve())
    return None


def main():
    # `rlscape sweep --slurm` writes scripts that run the rlscape command; this process's
    # executable is the Python interpreter, so the command's own path goes in RLSCAPE_EXE
    # (crates/sweep/src/engine.rs, `slurm_exe`), unless the user named another
    exe = _command_path()
    if exe is not None:
        os.environ.setdefault("RLSCAPE_EXE", exe)
    # Ctrl-C as for the binary: what installs its own handler (training, sweeps) stops cleanly
    # and exits 130; anything else ends at once, instead of waiting for Python's handler, which
    # cannot run while the command holds no GIL
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    from ._rlscape import cli

    sys.exit(cli(["rlscape", *sys.argv[1:]]))


if __name__ == "__main__":
    main()
