"""The built-in controllers (see modbot_control.controller.REGISTRY)."""
