"""The one error type of modbot_control."""


class ControlError(Exception):
    """A hardware, controller or manager request that cannot be carried out; the message says why."""
