"""What a served run prints, taken line by line for its client: `armctl serve` runs a motion through
the command line's own code (`armctl.cli.run.execute`), which prints its lead-in, summary and errors
to stdout and stderr and logs its warnings to the "armctl" logger's stream.

`lines_to(callback)` puts, for the block, streams in place of sys.stdout and sys.stderr and of
the armctl logger's handlers' stream that call `callback(stream, line)` for every complete line
("stdout" or "stderr", the line without its newline). Process-wide: the server makes sure only
one run prints at a time, and prints its own lines to the streams it saved before.
"""

from __future__ import annotations

import contextlib
import io
import logging
from collections.abc import Callable, Iterator

Line = Callable[[str, str], None]


class LineStream(io.TextIOBase):
    """A text stream that hands each complete line to `callback(name, line)`; not a terminal."""

    def __init__(self, name: str, callback: Line):
        self.name, self._callback, self._partial = name, callback, ""

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        lines = (self._partial + text).split("\n")
        self._partial = lines.pop()
        for line in lines:
            self._callback(self.name, line)
        return len(text)

    def flush(self) -> None:
        """Lines end at newlines; a partial line waits for its end (or `close`)."""

    def close(self) -> None:
        if self._partial:
            self._callback(self.name, self._partial)
            self._partial = ""
        super().close()


@contextlib.contextmanager
def lines_to(callback: Line) -> Iterator[None]:
    """Within the block, every line printed to stdout or stderr, or logged by armctl, goes to `callback`."""
    out, err = LineStream("stdout", callback), LineStream("stderr", callback)
    handlers = [h for h in logging.getLogger("armctl").handlers if isinstance(h, logging.StreamHandler)]
    saved = [h.setStream(err) for h in handlers]
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            yield
    finally:
        for handler, stream in zip(handlers, saved):
            handler.setStream(stream)
        out.close()
        err.close()


def collected() -> tuple[list[tuple[str, str]], Line]:
    """(lines, callback): a callback for `lines_to` that keeps the (stream, line) pairs in `lines`."""
    lines: list[tuple[str, str]] = []
    return lines, lambda stream, line: lines.append((stream, line))

