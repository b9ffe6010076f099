"""The one error type of modbot_planner."""


class PlanningError(Exception):
    """A request the planner cannot fulfil; the message says what, where and why, for the user as is.

    ``plan`` holds the partial result where there is one (a LIN that stopped part-way), else None.
    """

    def __init__(self, message, plan=None):
        super().__init__(message)
        self.plan = plan
