"""Errors raised by the GNSS file readers."""
from __future__ import annotations

import os


class FormatError(ValueError):
    """A malformed input file, located by file, line and field.

    ``str(err)`` reads like ``"brdc1820.10n, line 57, field 'sqrtA': expected a number,
    got 'abc'"``. Attributes: ``path`` (as given), ``file`` (base name), ``line``
    (1-based, or None for the whole file), ``field`` (or None), ``reason``.
    """

    def __init__(self, path, line: int | None, field: str | None, reason: str):
        self.path = str(path)
        self.file = os.path.basename(self.path)
        self.line = line
        self.field = field
        self.reason = reason
        parts = [self.file]
        if line is not None:
            parts.append(f"line {line}")
        if field is not None:
            parts.append(f"field '{field}'")
        super().__init__(", ".join(parts) + ": " + reason)


class EphemerisScreeningWarning(UserWarning):
    """A broadcast record flagged healthy was excluded because it disagrees with its
    neighbours (see :func:`deepnav.gnss.ephemeris.screen_neighbours`)."""
