"""modbot_bringup: the ``modbot`` command line."""
