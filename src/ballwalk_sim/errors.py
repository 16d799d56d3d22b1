"""User-facing errors: the CLI prints these as one line and exits non-zero."""


class BallwalkError(Exception):
    """A problem with the user's input or a run that cannot proceed (one-line message)."""


class NoGaitError(BallwalkError):
    """The requested parameters admit no gait (with the reason in the message)."""
