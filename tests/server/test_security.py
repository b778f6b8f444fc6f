"""Who may use the server: the policy as a pure function, then a real server on 127.0.0.1
probed with a raw websocket client and raw HTTP."""

from __future__ import annotations

import http.client
import urllib.error
import urllib.request

import pytest
from websockets.exceptions import InvalidStatus

from lab.server.security import (
    NEEDS_TOKEN,
    AccessPolicy,
    check_token,
    cookie_name,
    is_loopback,
    refusal,
)
from tests.server.wsclient import open_ws

TOKEN = "test-token-0123456789"
LOCAL = AccessPolicy(token=None, loopback=True)
TOKENED = AccessPolicy(token=TOKEN, loopback=False)


def req(policy, host="127.0.0.1:8080", origin=None, path="/", cookie=None, port=8080):
    headers = {"host": [host] if isinstance(host, str) else host}
    if origin is not None:
        headers["origin"] = [origin] if isinstance(origin, str) else origin
    if cookie is not None:
        headers["cookie"] = [cookie]
    return refusal(policy, path, headers, port)


# -- the policy ---------------------------------------------------------------------------------
def test_loopback_names():
    for host in (
        "127.0.0.1",
        "127.8.9.1",
        "::1",
        "[::1]",
        "localhost",
        "LOCALHOST.",
        "a.localhost",
    ):
        assert is_loopback(host), host
    for host in ("0.0.0.0", "::", "", "10.0.0.2", "evil.example", "localhost.evil.example"):
        assert not is_loopback(host), host


def test_policy_for_host():
    assert AccessPolicy.for_host("127.0.0.1") == LOCAL
    wide = AccessPolicy.for_host("0.0.0.0")
    assert not wide.loopback and wide.token and len(wide.token) >= 32
    assert AccessPolicy.for_host("0.0.0.0").token != wide.token  # random, not fixed
    assert AccessPolicy.for_host("127.0.0.1", TOKEN) == AccessPolicy(TOKEN, loopback=True)
    for bad in ("short", "x" * 257, "has space-123", "semi;colon123", "ümlaut-12345"):
        with pytest.raises(ValueError, match="token must be"):
            check_token(bad)


def test_cross_origin_refused_same_origin_and_no_origin_allowed():
    assert req(LOCAL) is None  # a non-browser client sends no Origin
    assert req(LOCAL, origin="http://127.0.0.1:8080") is None
    assert req(LOCAL, host="localhost:8080", origin="http://LocalHost:8080") is None
    assert req(LOCAL, host="127.0.0.1", origin="http://127.0.0.1:80") is None  # default port
    assert req(LOCAL, host="[::1]:8080", origin="http://[::1]:8080") is None
    for origin in (
        "http://evil.example",
        "http://evil.example:8080",
        "http://127.0.0.1:8081",  # another port is another origin
        "http://localhost:8080",  # another name too
        "https://127.0.0.1",  # the https default port is another port
        "null",
        "file://",
        "ws://127.0.0.1:8080x",
    ):
        reason = req(LOCAL, origin=origin)
        assert reason and "refused" in reason, origin
    assert "more than one Origin" in req(LOCAL, origin=["http://127.0.0.1:8080"] * 2)


def test_loopback_host_names_defeat_dns_rebinding():
    # evil.example resolving to 127.0.0.1 makes its page "same origin" with itself
    reason = req(LOCAL, host="evil.example:8080", origin="http://evil.example:8080")
    assert reason and "not a name of this machine" in reason
    for host in ([], ["127.0.0.1:8080", "127.0.0.1:8080"], ["a@127.0.0.1"], ["127.0.0.1:99999"]):
        assert req(LOCAL, host=host) == "the request names no single valid Host"
    # bound beyond loopback, the lab is reached by any name: the token guards it
    assert req(TOKENED, host="lab-box.lan:8080", path=f"/?token={TOKEN}") is None


def test_token_from_query_or_this_ports_cookie():
    assert req(TOKENED) == NEEDS_TOKEN
    assert req(TOKENED, path="/?token=wrong-token-0000") == NEEDS_TOKEN
    assert req(TOKENED, path=f"/?other=1&token={TOKEN}") is None
    assert req(TOKENED, cookie=f"a=b; {cookie_name(8080)}={TOKEN}") is None
    assert req(TOKENED, cookie=f"{cookie_name(9090)}={TOKEN}") == NEEDS_TOKEN  # another lab's
    assert req(TOKENED, cookie="garbage;;=\x00") == NEEDS_TOKEN
    # the token does not excuse a cross-origin page
    assert "refused" in req(TOKENED, origin="http://evil.example", path=f"/?token={TOKEN}")


# -- a real server ------------------------------------------------------------------------------
def _session():
    from lab.baselines import FrontierAgent
    from lab.session import Session

    return Session(agent=FrontierAgent(10), goals=10, seed=1)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    from lab.server import start

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LAB_HOME", str(tmp_path_factory.mktemp("lab_home")))
        session = _session()
        lab = start(session, host="127.0.0.1", port=0)
        yield lab
        session.close()
        lab.stop()


@pytest.fixture(scope="module")
def tokened(tmp_path_factory):
    """Bound to 127.0.0.1 (tests reach loopback only) but made to require a token."""
    from lab.server import start

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LAB_HOME", str(tmp_path_factory.mktemp("lab_home")))
        session = _session()
        lab = start(session, host="127.0.0.1", port=0, token=TOKEN)
        yield lab
        session.close()
        lab.stop()


def _refused(port, **kwargs) -> str:
    with pytest.raises(InvalidStatus) as e:
        open_ws(port, **kwargs).close()
    assert e.value.response.status_code == 403
    return bytes(e.value.response.body).decode()


def _accepted(port, **kwargs) -> None:
    ws = open_ws(port, **kwargs)
    try:
        assert ws.subprotocol.startswith("viser-v")
        assert ws.recv(timeout=30)  # the scene backlog: the server talks to it
    finally:
        ws.close()


def test_evil_origin_websocket_refused_on_loopback(served):
    body = _refused(served.port, origin="http://evil.example")
    assert "cross-origin request from 'http://evil.example' refused" in body
    _refused(served.port, origin="null")
    assert served.url == f"http://127.0.0.1:{served.port}"  # no token on loopback


def test_same_origin_and_originless_websockets_accepted(served):
    _accepted(served.port, origin=f"http://127.0.0.1:{served.port}")
    _accepted(served.port)


def test_rebound_host_refused_over_http(served):
    conn = http.client.HTTPConnection("127.0.0.1", served.port, timeout=30)
    conn.putrequest("GET", "/", skip_host=True)
    conn.putheader("Host", f"evil.example:{served.port}")
    conn.putheader("Origin", f"http://evil.example:{served.port}")
    conn.endheaders()
    response = conn.getresponse()
    assert response.status == 403 and b"not a name of this machine" in response.read()
    conn.close()
    with urllib.request.urlopen(served.url, timeout=30) as r:  # the page itself still loads
        assert r.status == 200 and b"<html" in r.read().lower()


def test_token_missing_refused_present_accepted(tokened):
    port = tokened.port
    assert tokened.url == f"http://127.0.0.1:{port}/?token={TOKEN}"
    assert NEEDS_TOKEN in _refused(port)
    assert NEEDS_TOKEN in _refused(port, path="/?token=not-the-token-00")
    _accepted(port, path=f"/?token={TOKEN}")
    _accepted(port, additional_headers={"Cookie": f"{cookie_name(port)}={TOKEN}"})
    assert NEEDS_TOKEN in _refused(port, additional_headers={"Cookie": f"other={TOKEN}"})
    _refused(port, path=f"/?token={TOKEN}", origin="http://evil.example")


def test_token_over_http_and_the_cookie_the_page_gets(tokened):
    port = tokened.port
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30)
    assert e.value.code == 403 and NEEDS_TOKEN in e.value.read().decode()
    with urllib.request.urlopen(tokened.url, timeout=30) as r:
        assert r.status == 200 and b"<html" in r.read().lower()
        cookie = r.headers["Set-Cookie"]
    assert cookie.startswith(f"{cookie_name(port)}={TOKEN};")
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    # the browser then opens its websocket (query dropped by viser's client) with that cookie
    jar = cookie.split(";")[0]
    _accepted(port, origin=f"http://127.0.0.1:{port}", additional_headers={"Cookie": jar})


def test_tokens_are_compared_in_constant_time_and_long_paths_refused():
    import http

    from lab.server import security

    assert security.token_matches(["abc", "secret-token"], "secret-token")
    assert not security.token_matches(["secret-tokeN", ""], "secret-token")
    assert security.path_refusal("/") is None
    assert security.path_refusal("/?token=abc") is None
    status, _ = security.path_refusal("/" + "x" * 5000)
    assert status == http.HTTPStatus.REQUEST_URI_TOO_LONG
    status, _ = security.path_refusal("/" + "x" * 300 + "/index.html")
    assert status == http.HTTPStatus.NOT_FOUND


def test_a_5000_character_path_is_answered_not_a_server_error(served):
    import urllib.error
    import urllib.request

    for path in ("/" + "x" * 5000, "/" + "y" * 400):
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{served.port}{path}", timeout=30)
            code = 200
        except urllib.error.HTTPError as e:
            code = e.code
        assert code in (404, 414), (path[:10], code)
