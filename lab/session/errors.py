"""The one error type of the session API."""

from __future__ import annotations


class SessionError(ValueError):
    """A session request was refused; the message names the problem.

    Raised before anything changes: the session is exactly as it was before the call.
    A ValueError so that the `lab` CLI prints it as one line.
    """
