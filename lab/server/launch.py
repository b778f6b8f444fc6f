"""Start a ViserServer with the lab page on it."""

from __future__ import annotations

import dataclasses

import viser

from lab.server.app import LabApp
from lab.session import Session


@dataclasses.dataclass
class LabServer:
    """A running lab page: the viser server, the app and where to find it."""

    server: viser.ViserServer
    app: LabApp
    host: str
    port: int

    @property
    def session(self) -> Session:
        return self.app.session

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{host}:{self.port}"

    def stop(self) -> None:
        self.app.close()
        self.server.stop()


def start(session: Session, host: str = "127.0.0.1", port: int = 8080, **app_kwargs) -> LabServer:
    """Serve ``session`` on ``host:port`` (port 0 = any free port; a busy port moves to the next)."""
    server = viser.ViserServer(host=host, port=port, verbose=False)
    try:
        app = LabApp(session, server, **app_kwargs)
    except BaseException:
        server.stop()
        raise
    return LabServer(server=server, app=app, host=host, port=server.get_port())
