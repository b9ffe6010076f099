"""The one error type of modbot_description."""


class ConfigError(Exception):
    """A robot configuration or module library that cannot be used.

    The message is meant for the user as it is: it names the file, the key and what is allowed.
    """
