"""Where what twin tells the user goes: the "twin" logger, whose messages (notes,
warnings, what `twin serve` sees) are written to stderr as they are, one a line, flushed.
Library modules log; they never print. A program that embeds twin can take the handler
off, or add its own: ``logging.getLogger("twin")``."""

from __future__ import annotations

import logging
import sys


class StderrHandler(logging.Handler):
    """The message alone, on the stderr of the moment, flushed; dropped when stderr is
    gone (after SIGHUP the terminal may be, and the clean-up that follows must go on)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
            sys.stderr.flush()
        except (OSError, ValueError):
            pass


def report_to_stderr() -> None:
    """Give the "twin" logger its stderr handler (once), at INFO."""
    logger = logging.getLogger("twin")
    if not any(isinstance(h, StderrHandler) for h in logger.handlers):
        logger.addHandler(StderrHandler())
    logger.setLevel(logging.INFO)
    logger.propagate = False
