"""The one exception the readers raise for bad input: :class:`InputError`.

``str(err)`` is one line that says where and what:
``"run.csv, line 12, column 'gx': expected a number, got 'abc'"``.
``line`` is 1-based (the line number an editor shows); it is ``None`` when the
problem is not tied to a line (a layout declared in code, a missing file).
"""
from __future__ import annotations

import os

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input data or a bad declared layout.

    Attributes
    ----------
    file : str
        Base name of the file (or a label such as ``'<ImuLayout>'``).
    line : int or None
        1-based line number in ``file``.
    field : str or None
        Column or header field concerned.
    reason : str
        What was wrong, without the location.
    """

    def __init__(self, file, line, field, reason: str):
        self.file = os.path.basename(str(file)) if file is not None else "<input>"
        self.line = None if line is None else int(line)
        self.field = field
        self.reason = " ".join(str(reason).split())  # always a single line
        super().__init__(self._format())

    def _format(self) -> str:
        parts = [self.file]
        if self.line is not None:
            parts.append(f"line {self.line}")
        if self.field is not None:
            parts.append(f"column '{self.field}'")
        return ", ".join(parts) + ": " + self.reason

    def __str__(self) -> str:  # ValueError.__str__ would show args; keep the formatted line
        return self._format()

    def __reduce__(self):  # picklable (multiprocessing / dask workers)
        return (self.__class__, (self.file, self.line, self.field, self.reason))
