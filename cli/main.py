"""The root ``cams`` application and the one place errors become exit codes.

Start-up cost matters (``cams --help`` is typed often): this module and the command modules
import only typer and the standard library at module level; each command imports its
library (torch, numpy, the Rust engine) in its body, when it runs.
"""

import contextlib
import os
import sys
import traceback
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import typer
from typer.core import TyperGroup

from cams.errors import CamsError, GoalError
from cli import (
    benchmark,
    dataset,
    geometry,
    hand,
    objects,
    preprocess,
    score,
    sim,
    synthesize,
    train,
)
from cli._console import print_error, print_note

if TYPE_CHECKING:
    # Typer's vendored click: the context type its group methods are declared with.
    from typer._click import Context

#: Exit status for bad input (a file, a value): the same as click's usage errors.
EXIT_BAD_INPUT = 2
#: Exit status after Ctrl-C: 128 + SIGINT, as a shell reports a process killed by it.
EXIT_INTERRUPTED = 130

#: Errors about a path the user gave: their input, not a bug, so a sentence and exit code 2.
_PATH_ERRORS = (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError)


def _debug() -> bool:
    """Whether ``CAMS_DEBUG`` asks for tracebacks (any value but empty or 0)."""
    return os.environ.get("CAMS_DEBUG", "") not in ("", "0")


def problems_of(err: BaseException) -> list[str] | None:
    """The sentences that explain ``err`` to a user, or None when it is a bug (a traceback)."""
    if isinstance(err, GoalError):
        return list(err.problems)
    if isinstance(err, CamsError):  # OutputFileError included
        return [str(err)]
    if isinstance(err, _PATH_ERRORS):
        name = err.filename
        if err.strerror and isinstance(name, str | bytes | os.PathLike):
            return [f"{err.strerror}: {os.fsdecode(name)}"]
        return [str(err)]
    if isinstance(err, MemoryError):
        # Raised by the engine or numpy for an input too large for this machine.
        detail = f" ({err})" if str(err) else ""
        return [f"not enough memory for this input{detail}; give a smaller one"]
    return None


@contextlib.contextmanager
def _user_errors() -> Iterator[None]:
    """Turn bad input and Ctrl-C into one line each and an exit code; let bugs through."""
    try:
        yield
    except KeyboardInterrupt:
        if _debug():
            traceback.print_exc()
        print_note("Interrupted.")
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except (CamsError, MemoryError, *_PATH_ERRORS) as err:
        problems = problems_of(err)
        if problems is None or _debug():
            raise
        # One line per problem, never re-wrapped; file names printed literally.
        for problem in problems:
            print_error(problem)
        print_note("Set CAMS_DEBUG=1 to see the traceback.")
        raise typer.Exit(EXIT_BAD_INPUT) from None


class _CamsGroup(TyperGroup):
    """The root group: parses and runs every command under :func:`_user_errors`.

    Here rather than only around ``app()``, so that Typer's test runner sees the same
    behaviour, and because Typer turns Ctrl-C into a silent exit before a caller could see it.
    """

    def make_context(self, *args: Any, **kwargs: Any) -> "Context":
        with _user_errors():
            return super().make_context(*args, **kwargs)

    def invoke(self, ctx: "Context") -> Any:
        with _user_errors():
            return super().invoke(ctx)


def make_app() -> typer.Typer:
    """The ``cams`` application with every command group."""
    app = typer.Typer(
        name="cams",
        cls=_CamsGroup,
        help="CAMS: hand-object manipulation synthesis with a Rust geometry engine.",
        no_args_is_help=True,
        pretty_exceptions_enable=False,
        add_completion=False,
    )
    app.add_typer(geometry.app, name="geometry", rich_help_panel="Engine")
    app.add_typer(hand.app, name="hand", rich_help_panel="Models")
    app.add_typer(objects.app, name="object", rich_help_panel="Models")
    app.add_typer(dataset.app, name="dataset", rich_help_panel="Pipeline")
    app.command(name="preprocess", rich_help_panel="Pipeline")(preprocess.preprocess)
    app.command(name="train", rich_help_panel="Pipeline")(train.train)
    app.command(name="synthesize", rich_help_panel="Pipeline")(synthesize.synthesize)
    app.command(name="score", rich_help_panel="Pipeline")(score.score)
    app.command(name="sim", rich_help_panel="Pipeline")(sim.sim)
    app.command(name="benchmark", rich_help_panel="Pipeline")(benchmark.benchmark)
    return app


app = make_app()


def main() -> None:
    """Entry point of the ``cams`` console script."""
    try:
        with _user_errors():  # also Ctrl-C while Typer builds the command, before it parses
            app()
    except typer.Exit as stop:  # raised here outside Typer, which would make it an exit code
        sys.exit(stop.exit_code)


if __name__ == "__main__":
    main()
