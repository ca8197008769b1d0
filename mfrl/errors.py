"""Errors that reach the user as one clear message (the CLI exits with status 2)."""

from __future__ import annotations


class MfrlError(Exception):
    """Base class for errors caused by user input, printed without a traceback."""


class SceneError(MfrlError):
    """A scene file is missing, malformed or inconsistent.

    The message names the file and, where there is one, the element.
    """

    def __init__(self, path, message: str, element: str | None = None, line: int | None = None):
        self.path = str(path)
        self.element = element
        self.line = line
        where = self.path if line is None else f"{self.path}:{line}"
        what = f" <{element}>" if element else ""
        super().__init__(f"{where}:{what} {message}")


class ConfigError(MfrlError):
    """A config value is unknown or invalid; the message names the key and what is allowed."""

    def __init__(self, key: str, message: str, source: str | None = None):
        self.key = key
        self.message = message
        self.source = source
        prefix = f"{source}: " if source else ""
        super().__init__(f"{prefix}config key '{key}': {message}")

    def in_file(self, source: object) -> ConfigError:
        """This error naming the config file ``source`` (unchanged if it names one already)."""
        return self if self.source else ConfigError(self.key, self.message, str(source))
