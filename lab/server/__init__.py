"""The lab in the browser: a viser page over a `lab.session.Session`."""

from lab.server.app import LabApp
from lab.server.launch import LabServer, start

__all__ = ["LabApp", "LabServer", "start"]
