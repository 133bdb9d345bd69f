"""The one exception type that the CLI turns into ``hmamp: error: ...`` and exit code 2."""

from __future__ import annotations


class UserError(Exception):
    """A problem the user can fix: a bad file, a bad value, a missing dependency.

    ``what`` says what is wrong, ``where`` names the file, option or value it was found in.
    """

    def __init__(self, what: str, where: str = "") -> None:
        self.what = what
        self.where = where
        super().__init__(self.line())

    def line(self) -> str:
        return f"{self.what} ({self.where})" if self.where else self.what
