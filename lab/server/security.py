"""Who may use the lab server: same-origin browsers, and beyond loopback only token holders.

- **Origin**: a browser names the page that opened a websocket in its ``Origin`` header; a
  request whose Origin is not this server (``http://evil.example`` driving a local lab) is
  refused, as Jupyter's server does. Non-browser clients send no Origin and are let through.
- **Host**: on loopback the ``Host`` must be a loopback name, so that a page whose own name
  resolves to 127.0.0.1 (DNS rebinding) is not "same origin" with the lab.
- **Token**: beyond loopback (or with ``--token``) every request, HTTP and websocket, must carry
  the token: ``?token=...`` in the URL (the page then gets it as an HttpOnly cookie, which the
  browser sends with its websocket, since viser's client drops the query from that URL).

viser answers HTTP and websockets alike through websockets' ``process_request`` hook, and
offers no way to add one; `guard_requests` wraps the hook viser passes while it starts.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hmac
import http
import http.cookies
import ipaddress
import logging
import re
import secrets
import threading
import urllib.parse
from collections.abc import Callable, Iterator

import websockets.asyncio.server as ws_server

log = logging.getLogger(__name__)

TOKEN_PARAM = "token"
TOKEN_RE = re.compile(r"[A-Za-z0-9._~-]{8,256}")  # URL-safe as is, long enough to guess hard
NEEDS_TOKEN = "this lab server needs its token: open the URL that `lab serve` printed"
MAX_REQUEST_PATH_CHARS = 2048  # the page's own URLs are a fraction of this


def is_loopback(host: str) -> bool:
    """True for names and addresses of this machine only (127.0.0.0/8, ::1, localhost)."""
    host = host.strip().strip("[]").lower().rstrip(".")
    if host == "localhost" or host.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def new_token() -> str:
    """A random token (32 URL-safe characters, 192 bits)."""
    return secrets.token_urlsafe(24)


def check_token(token: str) -> str:
    """``token`` if it is usable in a URL as is; else ValueError with one line."""
    if not isinstance(token, str) or not TOKEN_RE.fullmatch(token):
        raise ValueError(
            "a token must be 8-256 characters from A-Z a-z 0-9 . _ ~ - (so it fits a URL as is)"
        )
    return token


def cookie_name(port: int) -> str:
    # cookies are shared by every port of a host: one name per port keeps two labs apart
    return f"lab-token-{port}"


@dataclasses.dataclass(frozen=True)
class AccessPolicy:
    """What a request must show. ``token`` None: no token needed (loopback). ``loopback``: the
    server is bound to loopback only, so the Host must be a loopback name."""

    token: str | None
    loopback: bool

    @classmethod
    def for_host(cls, host: str, token: str | None = None) -> AccessPolicy:
        """Loopback binds need no token unless one is given; any other bind gets a random one."""
        loopback = is_loopback(host)
        if token is not None:
            check_token(token)
        elif not loopback:
            token = new_token()
        return cls(token=token, loopback=loopback)


def _split_host(value: str) -> tuple[str, int | None] | None:
    """``host[:port]`` -> (lowercase host, port or None); None when malformed."""
    if not value or any(c in value for c in "@/?#\\ "):
        return None
    try:
        parsed = urllib.parse.urlsplit("//" + value.strip())
        return (parsed.hostname or "").lower(), parsed.port
    except ValueError:
        return None


def _same_origin(origin: str, host: str) -> bool:
    """Does the Origin ``scheme://name[:port]`` name the server the request was sent to?"""
    try:
        parsed = urllib.parse.urlsplit(origin)
        origin_port = parsed.port
    except ValueError:
        return False
    if parsed.scheme not in ("http", "https") or not parsed.hostname:
        return False
    default = 443 if parsed.scheme == "https" else 80
    target = _split_host(host)
    if target is None:
        return False
    return (parsed.hostname.lower(), origin_port or default) == (target[0], target[1] or default)


def presented_tokens(path: str, cookie_header: str | None, port: int) -> list[str]:
    """Tokens a request carries: ``?token=`` values and this port's cookie."""
    query = urllib.parse.urlsplit(path).query
    found = urllib.parse.parse_qs(query, keep_blank_values=True).get(TOKEN_PARAM, [])
    if cookie_header:
        jar = http.cookies.SimpleCookie()
        with contextlib.suppress(http.cookies.CookieError):
            jar.load(cookie_header)
        if cookie_name(port) in jar:
            found.append(jar[cookie_name(port)].value)
    return found


def refusal(
    policy: AccessPolicy, path: str, headers: dict[str, list[str]], port: int
) -> str | None:
    """Why a request must be refused, in one line, or None to let it through.

    Args:
      path: the request target, query included.
      headers: header name (lowercase) -> every value sent under it.
      port: the local port the request arrived on.
    """
    hosts = headers.get("host", [])
    if len(hosts) != 1 or _split_host(hosts[0]) is None:
        return "the request names no single valid Host"
    host = hosts[0]
    if policy.loopback and not is_loopback(_split_host(host)[0]):
        return f"Host {host!r} is not a name of this machine (the lab serves loopback only)"
    origins = headers.get("origin", [])
    if len(origins) > 1:
        return "the request names more than one Origin"
    if origins and not _same_origin(origins[0], host):
        return f"cross-origin request from {origins[0]!r} refused"
    if policy.token is not None:
        tokens = presented_tokens(path, ";".join(headers.get("cookie", [])), port)
        if not token_matches(tokens, policy.token):
            return NEEDS_TOKEN
    return None


def token_matches(tokens: list[str], token: str) -> bool:
    """Whether any of `tokens` is `token`, in constant time: no timing hint about how much of
    a guess was right."""
    return any(hmac.compare_digest(t.encode(), token.encode()) for t in tokens)


def path_refusal(path: str) -> tuple[int, str] | None:
    """(status, reason) for a request target no file of the page can have, else None: one too
    long for the file system must be refused here, not fail where viser looks it up."""
    if len(path) > MAX_REQUEST_PATH_CHARS:
        return http.HTTPStatus.REQUEST_URI_TOO_LONG, "the request path is too long"
    if any(len(part) > 255 for part in path.partition("?")[0].split("/")):
        return http.HTTPStatus.NOT_FOUND, "no such page"
    return None


def _header_lists(headers) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for name, value in headers.raw_items():
        out.setdefault(name.lower(), []).append(value)
    return out


def _checked(policy: AccessPolicy, inner: Callable | None) -> Callable:
    """viser's ``process_request`` behind the policy: a refused request gets 403 and its reason."""

    def process_request(connection, request):
        port = connection.local_address[1]
        bad = path_refusal(request.path)
        if bad is not None:
            return connection.respond(bad[0], f"NTS Lab: {bad[1]}\n")
        reason = refusal(policy, request.path, _header_lists(request.headers), port)
        if reason is not None:
            log.info("lab server: refused %s: %s", request.path.partition("?")[0], reason)
            return connection.respond(http.HTTPStatus.FORBIDDEN, f"NTS Lab: {reason}\n")
        return inner(connection, request) if inner is not None else None

    return process_request


def _with_cookie(policy: AccessPolicy, inner: Callable | None) -> Callable:
    """Hand the token to the page as a cookie when its URL carried it."""

    def process_response(connection, request, response):
        if inner is not None:
            response = inner(connection, request, response) or response
        if policy.token is None or request.headers.get("Upgrade", "").lower() == "websocket":
            return response
        port = connection.local_address[1]
        if token_matches(presented_tokens(request.path, None, port), policy.token):
            response.headers["Set-Cookie"] = (
                f"{cookie_name(port)}={policy.token}; HttpOnly; SameSite=Strict; Path=/"
            )
        return response

    return process_response


_PATCH_LOCK = threading.Lock()


@contextlib.contextmanager
def guard_requests(policy: AccessPolicy) -> Iterator[list[int]]:
    """While open, websockets servers started in this process check requests with ``policy``.

    Yields a list that gains one entry per guarded start: a caller that finds it empty must not
    serve (viser no longer starts the way this module expects). The lock keeps two servers
    started at once from taking each other's policy.
    """
    starts: list[int] = []
    with _PATCH_LOCK:
        original = ws_server.serve

        def serve(handler, *args, process_request=None, process_response=None, **kwargs):
            starts.append(1)
            return original(
                handler,
                *args,
                process_request=_checked(policy, process_request),
                process_response=_with_cookie(policy, process_response),
                **kwargs,
            )

        ws_server.serve = serve
        try:
            yield starts
        finally:
            ws_server.serve = original
