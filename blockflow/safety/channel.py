"""The operator's command channel: keyboard lines and a UNIX socket for scripts.

Every line is handed to `SafetySystem.operator_command`: an event marked `operator: true`
(queued for the next tick), or `help`, `level`, `log` — or to any `command(line) -> reply`
given instead (`blockflow run --control-socket` gives one that also takes the tune
commands, blockflow.tune). Over the socket each line gets one reply line (line breaks in a
reply become " | "); a line longer than `MAX_LINE` is refused unread. From a shell::

    blockflow run graphs/sim.yaml --clock wall --safety-socket /tmp/omnimobot.sock &
    echo Approval | socat - UNIX-CONNECT:/tmp/omnimobot.sock
    python -m blockflow.safety.channel /tmp/omnimobot.sock level

A reply is an `Answer`: its text, and `error` when the command was not done as asked (an
unknown command, a wrong argument, a refusal). A line that is a JSON object
`{"command": LINE}` gets the JSON object `{"reply": TEXT, "error": BOOL}` (its line breaks
kept; with `"pending": true` for a `tune set` accepted and not applied yet): `send(path,
line)` asks so, and the script above exits 1 on an error, 2 when it cannot reach the
socket, 4 on a change still queued (blockflow.safety.answer.EXIT_QUEUED).
"""

from __future__ import annotations

import json
import os
import socket
import socketserver
import stat
import sys
import threading
from collections.abc import Callable

from .answer import Answer, exit_code, refusal

MAX_LINE = 16 * 1024
"""The longest command line the socket takes, in bytes (a longer one is refused unread and
not echoed): ample for a `tune set` of `MAX_PATHS` values, and what a line costs the
serving thread stays within a few ms, which the domains' threads would wait for (the GIL; a
10 MB line stalled the control for ~0.2 s)."""


READ_MAX = 2 * MAX_LINE + 64
"""The longest socket line read: a command of `MAX_LINE` bytes as a JSON request (its quotes
and backslashes escaped)."""

def _command(handler) -> Callable[[str], str]:
    """A safety system's `operator_command`, or a `command(line)` function itself."""
    return handler if callable(handler) else handler.operator_command


class CommandServer:
    """Serves `safety.operator_command` (or a `command(line)`) on a UNIX stream socket at
    `path` (a thread)."""

    def __init__(self, safety, path: str):
        self.path = path
        if os.path.lexists(path):
            _remove_stale(path)
        command = _command(safety)

        class Handler(socketserver.StreamRequestHandler):
            def handle(self):
                while raw := self.rfile.readline(READ_MAX + 1):
                    asked = raw.lstrip().startswith(b"{")          # a JSON request
                    line = _line(raw, asked)
                    if line is None:                  # too long: refused unread, not echoed
                        while raw and not raw.endswith(b"\n"):
                            raw = self.rfile.readline(READ_MAX)
                        line = refusal(f"refused: a command line is at most "
                                       f"{MAX_LINE // 1024} KiB")
                    answer = line if isinstance(line, Answer) else _answer(command, line)
                    if asked:
                        data = {"reply": str(answer), "error": answer.error}
                        if answer.pending:
                            data["pending"] = True
                        text = json.dumps(data, ensure_ascii=False)
                    else:
                        text = answer.replace("\n", " | ")
                    self.wfile.write((text + "\n").encode("utf-8"))
                    self.wfile.flush()

        class Server(socketserver.ThreadingMixIn, socketserver.UnixStreamServer):
            daemon_threads = True

        try:
            self._server = Server(path, Handler)
        except OSError as error:
            raise type(error)(f"{path}: cannot serve commands there: "
                              f"{error.strerror or error}") from None
        self._thread = threading.Thread(target=self._server.serve_forever, args=(0.05,),
                                        name="safety-socket", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=2)
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass


def _remove_stale(path: str) -> None:
    """A socket file left by a run that ended: remove it; refuse if someone listens, and
    any other file (it is not ours to remove)."""
    if not stat.S_ISSOCK(os.lstat(path).st_mode):
        raise FileExistsError(f"{path} exists and is not a socket: not removed (name another "
                              f"path)")
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        probe.connect(path)
    except OSError:
        os.unlink(path)
        return
    finally:
        probe.close()
    raise OSError(f"{path}: another run is serving safety commands there")


def _line(raw: bytes, asked: bool) -> str | Answer | None:
    """The command in one socket line (`asked`: a JSON request), a refusal of a malformed
    request, or None when the command is longer than `MAX_LINE`."""
    if len(raw.rstrip(b"\n")) > (READ_MAX if asked else MAX_LINE):
        return None
    text = raw.decode("utf-8", "replace")
    if not asked:
        return text
    try:
        request = json.loads(text)
    except ValueError:
        request = None
    line = request.get("command") if isinstance(request, dict) else None
    if not isinstance(line, str):
        return refusal('refused: a request is one line {"command": LINE}')
    return None if len(line.strip().encode("utf-8")) > MAX_LINE else line


def _answer(command, line: str) -> Answer:
    """The reply to one command line: a command that raises replies with its error (the
    socket's server and the keyboard's thread go on reading)."""
    line = line.strip()
    try:
        reply = command(line) if line else ""
    except Exception as error:
        return refusal(f"error: {type(error).__name__}: {error}")
    return reply if isinstance(reply, Answer) else Answer(reply)


def serve(safety, path: str) -> CommandServer:
    return CommandServer(safety, path)


def send(path: str, line: str, timeout: float = 2.0) -> Answer:
    """Send one command line to a running system's socket; return its reply (`error`: the
    command was not done as asked). OSError: no socket there (said "cannot connect to
    PATH: ..."), or no whole reply within `timeout` s."""
    request = json.dumps({"command": line.strip()}, ensure_ascii=False)
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as client:
        client.settimeout(timeout)
        try:
            client.connect(path)
        except OSError as error:
            raise type(error)(f"cannot connect to {path}: {error.strerror or error}") from None
        client.sendall(request.encode("utf-8") + b"\n")
        reply = b""
        while not reply.endswith(b"\n"):
            try:
                chunk = client.recv(4096)
            except TimeoutError:
                raise TimeoutError(f"{path}: no reply within {timeout:g} s") from None
            if not chunk:
                raise ConnectionError(f"{path}: the connection closed before the reply")
            reply += chunk
    try:
        data = json.loads(reply.decode("utf-8"))
        return Answer(data["reply"], error=bool(data["error"]),
                      pending=bool(data.get("pending", False)))
    except (ValueError, TypeError, KeyError):
        return refusal(f"{path}: not a reply of blockflow: {reply.decode('utf-8', 'replace')!r}")


def keyboard(safety, stream=None, write: Callable[[str], None] | None = None) -> threading.Thread:
    """Read operator lines from `stream` (stdin) in a daemon thread; `write` the replies."""
    stream = sys.stdin if stream is None else stream
    write = write or (lambda text: print(text, flush=True))
    command = _command(safety)

    def read():
        for line in stream:
            reply = _answer(command, line)
            if reply:
                write(reply)

    thread = threading.Thread(target=read, name="safety-keyboard", daemon=True)
    thread.start()
    return thread


def main(argv: list[str] | None = None) -> int:
    """`python -m blockflow.safety.channel SOCKET COMMAND...`: the reply on stdout; exit 0,
    1 when the reply is an error (or the usage is wrong), 2 when the socket cannot be
    reached, 4 (`EXIT_QUEUED`) when a `tune set` was accepted but has not landed yet."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 2:
        print("usage: python -m blockflow.safety.channel SOCKET COMMAND…", file=sys.stderr)
        return 1
    try:
        answer = send(args[0], " ".join(args[1:]), timeout=10.0)   # (a set waits 2 s)
    except OSError as error:
        print(f"blockflow.safety.channel: {error}", file=sys.stderr)
        return 2
    print(answer)
    return exit_code(answer)


if __name__ == "__main__":
    sys.exit(main())
