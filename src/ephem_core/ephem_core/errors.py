"""Exception types of the ephem core. User errors carry a message that names the problem."""


class EphemError(Exception):
    """Base of every error ephem raises on purpose."""


class ConfigError(EphemError):
    """A configuration file or value is invalid; the message names the parameter."""


class SubtreeParseError(EphemError):
    """A subtree string is not a valid subtree.

    ``position`` is the 0-based character offset where the problem was found.
    """

    def __init__(self, message: str, position: int = 0):
        super().__init__(f"{message} (at position {position})")
        self.reason = message
        self.position = position


class BagError(EphemError):
    """A bag cannot be written, read or recovered; the message starts with the bag's path."""


class ReferenceDataError(EphemError):
    """A KT-BT reference log cannot be parsed; the message names the file and line."""
