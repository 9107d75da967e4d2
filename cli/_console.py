"""How the CLI prints: text that comes from files or users is shown as it is, never as markup.

A mesh file named ``a[/b].obj`` would crash rich's markup parser and one named ``[blink].obj``
would lose its name, so every message goes through :func:`plain` (a :class:`rich.text.Text`,
which rich prints without parsing). Control characters (a newline, a terminal escape) are
written as escapes, so one problem stays one line and a file name cannot drive the terminal.
rich is imported on first use only: ``cams --help`` must not pay for it more than Typer does.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console
    from rich.text import Text

__all__ = ["plain", "print_error", "print_note", "printable", "stderr_console"]


def printable(text: str) -> str:
    """``text`` with each non-printable character (newline, tab, ESC...) as its Python escape."""
    if text.isprintable():
        return text
    return "".join(char if char.isprintable() else repr(char)[1:-1] for char in text)


def plain(text: str, style: str = "") -> Text:
    """``text`` for rich (a message, a table cell): printed literally, on one line, in ``style``."""
    from rich.text import Text

    return Text(printable(text), style=style)


def stderr_console() -> Console:
    """A console on the current ``sys.stderr``: problems and progress; stdout carries results."""
    from rich.console import Console

    return Console(stderr=True)


def print_error(message: str) -> None:
    """Print ``Error: message`` on stderr as one line: the prefix styled, the message literal."""
    from rich.text import Text

    line = Text.assemble(("Error:", "bold red"), " ", plain(message))
    # soft_wrap: never re-wrapped to the terminal's width; scripts and tests read these lines.
    stderr_console().print(line, soft_wrap=True)


def print_note(message: str) -> None:
    """Print a dim, literal note on stderr (a hint after an error, "Interrupted.")."""
    stderr_console().print(plain(message, style="dim"), soft_wrap=True)
