"""A command's reply: its text (`Answer` is a str) and whether it is an error (`error`: the
command was not done as asked: unknown, a wrong argument, refused) or not done yet
(`pending`: a `tune set` accepted and still queued, its domain not at its next tick). The
safety system's operator commands and the tune commands answer so; the command channel
passes it on (`blockflow tune` and `python -m blockflow.safety.channel` exit 1 on an
error, `EXIT_QUEUED` on a change not applied yet)."""

from __future__ import annotations

EXIT_QUEUED = 4
"""The exit code of `blockflow tune set` (and `python -m blockflow.safety.channel`) when the
change was accepted but has not landed yet: the run reached no tick boundary of its domain
while the command waited (2 s; a long period, a stopped process). It lands at the next one
(`tune log` and `tune get` tell when); a script that needs the new value in effect waits
for it there."""


class Answer(str):
    error: bool = False
    pending: bool = False

    def __new__(cls, text: str = "", error: bool = False, pending: bool = False):
        answer = super().__new__(cls, text)
        answer.error = error
        answer.pending = pending
        return answer


def refusal(text: str) -> Answer:
    """An Answer that is an error."""
    return Answer(text, error=True)


def exit_code(answer: Answer) -> int:
    """What a command-line client exits with for this reply: 1 an error, `EXIT_QUEUED` not
    applied yet, else 0."""
    return 1 if answer.error else EXIT_QUEUED if answer.pending else 0
