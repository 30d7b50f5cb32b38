"""The `turboelectric` command line (entry point `turboelectric.cli:main`): the shell in
`cli.shell`, the commands in `cli.points`, `cli.studies`, `cli.fleet` and `cli.hybrid`, registered on
import.

The one place in the package that imports the layers below inside functions: each command
imports what it runs in its body, so that `turboelectric --help`, a command's help and a
refused argument answer without waiting for every study's imports (the rest of the package
imports at the top of each module, but for the cycles, the optional dependencies and the
few imports kept out of a lower layer's start that its comments name)."""

from turboelectric.cli import fleet, hybrid, points, studies  # noqa: F401  (the commands register themselves on the app)
from turboelectric.cli.shell import USER_ERRORS, Interrupted, app, controller_of, main

__all__ = ["USER_ERRORS", "Interrupted", "app", "controller_of", "main"]
