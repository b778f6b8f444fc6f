"""Start a ViserServer with the lab page on it, behind the access policy and the upload limit."""

from __future__ import annotations

import dataclasses
import urllib.parse

import viser

from lab.server.app import LabApp
from lab.server.security import TOKEN_PARAM, AccessPolicy, guard_requests
from lab.server.upload_limit import UploadLimit
from lab.session import Session


@dataclasses.dataclass
class LabServer:
    """A running lab page: the viser server, the app and where to find it."""

    server: viser.ViserServer
    app: LabApp
    host: str
    port: int
    policy: AccessPolicy
    uploads: UploadLimit

    @property
    def session(self) -> Session:
        return self.app.session

    @property
    def url(self) -> str:
        """Where to open the lab; carries the token when the server needs one."""
        host = "127.0.0.1" if self.host in ("0.0.0.0", "::", "") else self.host
        host = f"[{host}]" if ":" in host else host
        query = (
            ""
            if self.policy.token is None
            else "/?" + urllib.parse.urlencode({TOKEN_PARAM: self.policy.token})
        )
        return f"http://{host}:{self.port}{query}"

    def stop(self) -> None:
        self.app.close()
        self.server.stop()


def start(
    session: Session,
    host: str = "127.0.0.1",
    port: int = 8080,
    *,
    token: str | None = None,
    **app_kwargs,
) -> LabServer:
    """Serve ``session`` on ``host:port`` (port 0 = any free port; a busy port moves to the next).

    Cross-origin requests are refused. Beyond loopback every request needs a token: ``token``,
    or a random one when None (read it from `LabServer.url`); on loopback only a given
    ``token`` is required. Uploads over ``session.max_upload_bytes`` are cut off as they stream.
    """
    policy = AccessPolicy.for_host(host, token)
    with guard_requests(policy) as guarded:
        server = viser.ViserServer(host=host, port=port, verbose=False)
    if not guarded:
        server.stop()
        raise RuntimeError(
            "viser did not start through websockets' serve(): refusing to serve without "
            "the origin and token checks (is viser newer than this lab supports?)"
        )
    try:
        app = LabApp(session, server, **app_kwargs)

        def refuse(client_id: int, text: str) -> None:
            client = server.get_clients().get(client_id)
            if client is not None:  # a raw websocket that never sent a camera is no page
                app.notify(client, "Upload refused", text, error=True)

        uploads = UploadLimit(server, max_bytes=lambda: session.max_upload_bytes, refuse=refuse)
    except BaseException:
        server.stop()
        raise
    return LabServer(
        server=server,
        app=app,
        host=host,
        port=server.get_port(),
        policy=policy,
        uploads=uploads,
    )
