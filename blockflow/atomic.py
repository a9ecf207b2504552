"""Files written whole or not at all: `replacing(path)` gives a temporary name in the same
folder to write; when the writing ends without an error the file takes `path`'s place in one
rename (a reader, or a crash, sees the old file or the new one, never a part), else the
temporary file is removed and `path` is left as it was."""

from __future__ import annotations

import contextlib
import os


@contextlib.contextmanager
def replacing(path: str):
    folder, name = os.path.split(os.fspath(path))
    temporary = os.path.join(folder, f".{name}.tmp-{os.getpid()}")
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(temporary)
        raise
