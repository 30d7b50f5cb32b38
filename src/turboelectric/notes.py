"""Known limitations of the model met in a run, raised where they are found (a schedule
that cannot hold its floor at some envelope points, say) as `ModelNote` warnings. A run's
shell (report.progress.collect_notes) turns them into lines of its JSON and its report;
other warnings (a library's) pass through untouched."""


class ModelNote(UserWarning):
    """A limitation of the model met in this run: data for the report, not a bug."""
