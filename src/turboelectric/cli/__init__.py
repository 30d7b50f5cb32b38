"""The `turboelectric` command line (entry point `turboelectric.cli:main`): the shell in
`cli.shell`, the commands in `cli.points`, `cli.studies`, `cli.fleet` and `cli.hybrid`, registered on
import."""

from turboelectric.cli import fleet, hybrid, points, studies  # noqa: F401  (the commands register themselves on the app)
from turboelectric.cli.shell import USER_ERRORS, Interrupted, app, controller_of, main

__all__ = ["USER_ERRORS", "Interrupted", "app", "controller_of", "main"]
