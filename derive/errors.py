"""The one error type every stage raises for bad user input."""

from __future__ import annotations


class ModelError(Exception):
    """Bad input: names the file, the field path and the reason (printed as one line, exit 2)."""

    def __init__(self, file: str, field: str, reason: str) -> None:
        self.file = file
        self.field = field
        self.reason = reason
        super().__init__(f"{file}: {field}: {reason}")

    def __reduce__(self):  # a worker process's error reaches the client whole
        return (type(self), (self.file, self.field, self.reason))
