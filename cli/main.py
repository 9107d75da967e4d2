"""The root ``cams`` application and the one place errors become exit codes."""

import os
import sys

import typer
from rich.console import Console

from cams.errors import CamsError, GoalError
from cli import geometry, hand, objects, score

#: Printed to stderr; stdout carries results only.
err_console = Console(stderr=True)


def make_app() -> typer.Typer:
    app = typer.Typer(
        name="cams",
        help="CAMS: hand-object manipulation synthesis with a Rust geometry engine.",
        no_args_is_help=True,
        pretty_exceptions_enable=False,
        add_completion=False,
    )
    app.add_typer(geometry.app, name="geometry", rich_help_panel="Engine")
    app.add_typer(hand.app, name="hand", rich_help_panel="Models")
    app.add_typer(objects.app, name="object", rich_help_panel="Models")
    app.command(name="score", rich_help_panel="Pipeline")(score.score)
    return app


app = make_app()


def main() -> None:
    """Entry point of the ``cams`` console script."""
    try:
        app(standalone_mode=True)
    except (CamsError, FileNotFoundError) as err:
        if os.environ.get("CAMS_DEBUG"):
            raise
        # One line per problem, never re-wrapped: scripts and tests read these sentences.
        problems = err.problems if isinstance(err, GoalError) else [str(err)]
        for problem in problems:
            err_console.print(f"[bold red]Error:[/] {problem}", highlight=False, soft_wrap=True)
        err_console.print("Set CAMS_DEBUG=1 to see the traceback.", style="dim")
        sys.exit(2)


if __name__ == "__main__":
    main()
