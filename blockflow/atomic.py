"""Files written whole or not at all: `replacing(path)` gives a temporary name in the same
folder to write; when the writing ends without an error the file takes `path`'s place in one
rename (a reader, or a crash, sees the old file or the new one, never a part), else the
temporary file is removed and `path` is left as it was. A symlink at `path` stays: the file
it points to is replaced (the temporary name is in that file's folder); the new file keeps
the old one's permission bits (a new file gets the umask's default)."""

from __future__ import annotations

import contextlib
import os
import stat


@contextlib.contextmanager
def replacing(path: str):
    target = os.path.realpath(path)            # through a symlink (or a chain of them)
    folder, name = os.path.split(target)
    temporary = os.path.join(folder, f".{name}.tmp-{os.getpid()}")
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        mode = None
    try:
        yield temporary
        if mode is not None:
            os.chmod(temporary, mode)
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(temporary)
        raise
