"""Progress of a long run for the person waiting on it, and the model's notes beside it.

On a terminal a run shows a spinner with its current stage and the time elapsed; anywhere
else (a CI log, `nohup`, a pipe) a spinner prints nothing, so each stage is one line on
stderr with the time elapsed since the run started. A study reports stages by calling the
object with a description; repeated descriptions print once.

A known limitation of the model met during a run (a schedule that cannot hold its floor
somewhere in the envelope, say) is raised in the lower layers as a `ModelNote` warning;
`collect_notes` turns those into plain lines, so a run prints no source path and its
summary and report can carry them as data.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
import warnings

from turboelectric.notes import ModelNote


class StageLog:
    """Report stages of a run: a spinner on a terminal, a line per stage elsewhere.

    `label` prefixes each line (the command's name); `stream` defaults to stderr;
    `interactive` forces one of the two modes (default: whether the stream is a terminal).
    Off a terminal a stage's line is printed once the stage has lasted `delay` seconds, or
    when the next stage starts: a run that ends (or fails on a bad input) within `delay`
    prints nothing but its own result or its one error line."""

    def __init__(self, label: str = "turboelectric", *, stream=None, interactive: bool | None = None,
                 delay: float = 2.0):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.interactive = self.stream.isatty() if interactive is None else interactive
        self.delay = delay
        self._last = None
        self._t0 = None
        self._bar = None
        self._task = None
        self._lock = threading.Lock()
        self._pending = None  # (stage, elapsed at its start, timer) not printed yet
        self._printed = False

    def __enter__(self) -> StageLog:
        self._t0 = time.perf_counter()
        if self.interactive:
            from rich.console import Console  # noqa: PLC0415  (rich only on a terminal)
            from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn  # noqa: PLC0415

            self._bar = Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                                 transient=True, console=Console(file=self.stream))
            self._bar.__enter__()
            self._task = self._bar.add_task("starting", total=None)
        return self

    def __exit__(self, kind, value, tb) -> None:
        if self._bar is not None:
            self._bar.__exit__(kind, value, tb)
            self._bar = None
            return
        with self._lock:
            pending, self._pending = self._pending, None
        if pending is not None:
            pending[2].cancel()
            if kind is None and self._printed:
                self._line(pending[0], pending[1])
        if kind is None and self._printed:
            self._line("done", self.elapsed())

    def elapsed(self) -> float:
        """Seconds since the run started [s]."""
        return 0.0 if self._t0 is None else time.perf_counter() - self._t0

    def _line(self, text: str, at: float) -> None:
        self._printed = True
        print(f"[{at:7.1f} s] {self.label}: {text}", file=self.stream, flush=True)

    def _due(self, stage: str) -> None:
        with self._lock:
            if self._pending is not None and self._pending[0] == stage:
                _, at, _ = self._pending
                self._pending = None
                self._line(stage, at)

    def __call__(self, stage: str) -> None:
        if stage == self._last:
            return
        self._last = stage
        if self._bar is not None:
            self._bar.update(self._task, description=stage)
            return
        if self._t0 is None:
            return
        with self._lock:
            pending, self._pending = self._pending, None
            if pending is not None:
                pending[2].cancel()
                self._line(pending[0], pending[1])
            timer = threading.Timer(self.delay, self._due, args=(stage,))
            timer.daemon = True
            self._pending = (stage, self.elapsed(), timer)
        timer.start()


class Notes:
    """The model's notes caught so far, one line each, repeats dropped, in order (a live
    view: read it at any point of the run)."""

    def __init__(self):
        self._lines: list[str] = []

    def add(self, message) -> None:
        text = " ".join(str(message).split())
        if text not in self._lines:
            self._lines.append(text)

    def lines(self) -> list[str]:
        return list(self._lines)

    def __iter__(self):
        return iter(self.lines())

    def __bool__(self) -> bool:
        return bool(self._lines)


@contextlib.contextmanager
def collect_notes():
    """Catch the model's notes (turboelectric.notes.ModelNote warnings) raised inside;
    yields their `Notes` instead of printing them with their source path. Every other
    warning is shown as it would have been."""
    notes = Notes()
    with warnings.catch_warnings():
        shown = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, ModelNote):
                notes.add(message)
            else:
                shown(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        warnings.simplefilter("always", ModelNote)
        yield notes
