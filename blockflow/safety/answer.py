"""A command's reply: its text (`Answer` is a str) and whether it is an error (`error`: the
command was not done as asked: unknown, a wrong argument, refused). The safety system's
operator commands and the tune commands answer so; the command channel passes it on
(`blockflow tune` and `python -m blockflow.safety.channel` exit 1 on an error)."""

from __future__ import annotations


class Answer(str):
    error: bool = False

    def __new__(cls, text: str = "", error: bool = False):
        answer = super().__new__(cls, text)
        answer.error = error
        return answer


def refusal(text: str) -> Answer:
    """An Answer that is an error."""
    return Answer(text, error=True)
