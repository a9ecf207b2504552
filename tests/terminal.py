"""For the tests that draw on a pseudo-terminal: what its programs wrote, to the end."""

import os


def read_to_end(master: int) -> bytes:
    """Everything written to the pty whose master is `master`, until its slave side is
    closed (EIO or an empty read); the master is closed then."""
    raw = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:                    # EIO: the slave side is closed
            break
        if not chunk:
            break
        raw += chunk
    os.close(master)
    return raw
