"""What a benchmark prints, kept so that it can also be written as a Markdown page.

The benchmarks are scripts (``python benchmarks/bench_X.py`` or ``make bench``, which runs
them from this folder), so they import this module by its bare name.
"""
from __future__ import annotations


class Page:
    """Lines printed as they come and written as a page at the end.

    Examples
    --------
    >>> page = Page()
    >>> page.say("| a | b |")
    | a | b |
    >>> page.text("Timing", "python benchmarks/bench_x.py --out x.md").splitlines()[2]
    'Printed by `python benchmarks/bench_x.py --out x.md` (also run by `make bench`).'
    """

    def __init__(self):
        self.lines = []

    def say(self, text: str = "") -> None:
        """Print a line now and keep it for the page."""
        print(text, flush=True)
        self.lines.append(text)

    def text(self, title: str, command: str, run_by: str = "`make bench`") -> str:
        """The page: a title, the command that printed it, and every line said."""
        return (f"# {title}\n\nPrinted by `{command}` (also run by {run_by}).\n\n"
                + "\n".join(self.lines) + "\n")

    def write(self, out, title: str, command: str, run_by: str = "`make bench`") -> None:
        """Write :meth:`text` to ``out`` (atomically: a failed write leaves no half page)."""
        from visuotactile.io import write_text_atomic

        write_text_atomic(out, self.text(title, command, run_by))
