"""The one error type of modbot_kdl."""


class ModelError(ValueError):
    """A robot model, joint vector or request that cannot be used; the message says what and where."""
