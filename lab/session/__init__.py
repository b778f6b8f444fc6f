"""The headless lab: one thread-safe `Session` that the server, tests and scripts drive."""

from lab.session.errors import SessionError
from lab.session.session import Session
from lab.session.training import Training
from lab.session.uploads import DEFAULT_MAX_UPLOAD_BYTES, sanitize_filename
from lab.session.validators import MAX_SPEED, MOTION_NAMES
from lab.session.views import expanded_nodes, node_depths, tree_arrays
from lab.session.xla import prefer_single_threaded_xla

__all__ = [
    "DEFAULT_MAX_UPLOAD_BYTES",
    "MAX_SPEED",
    "MOTION_NAMES",
    "Session",
    "SessionError",
    "Training",
    "expanded_nodes",
    "node_depths",
    "prefer_single_threaded_xla",
    "sanitize_filename",
    "tree_arrays",
]
