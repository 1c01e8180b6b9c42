"""Errors about a project file's contents, raised by the validators in core and io alike."""
from __future__ import annotations

import os


class ProjectError(ValueError):
    """A project file that cannot be used. The message names the file and the field."""

    def __init__(self, path: str | os.PathLike, where: str, reason: str):
        self.path, self.where, self.reason = str(path), where, reason
        super().__init__(f"{self.path}: {where}: {reason}" if where else f"{self.path}: {reason}")
