"""A raw websocket client that speaks viser's protocol, to probe the lab server as an outsider."""

from __future__ import annotations

import time

import msgspec
import viser
import zstandard
from viser import _messages
from websockets.sync.client import ClientConnection, connect

PROTOCOL = f"viser-v{viser.__version__}"


def open_ws(port: int, path: str = "/", **kwargs) -> ClientConnection:
    """A websocket to the lab on 127.0.0.1 (kwargs: ``origin``, ``additional_headers``)."""
    return connect(
        f"ws://127.0.0.1:{port}{path}",
        subprotocols=[PROTOCOL],
        max_size=None,
        open_timeout=30,
        **kwargs,
    )


def send(ws: ClientConnection, message: _messages.Message) -> None:
    ws.send(msgspec.msgpack.encode(message.as_serializable_dict()))


def decode(raw: bytes) -> list[dict]:
    """One server frame -> its messages (16-byte header, zstd msgpack; binary tail ignored)."""
    n_inner = int.from_bytes(raw[:8], "little")
    n_comp = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16 : 16 + n_comp], max_output_size=n_inner)
    return list(msgspec.msgpack.decode(inner)["messages"])


_pending: dict[int, list[dict]] = {}  # id(connection) -> messages received, not yet matched


def wait_for(ws: ClientConnection, pred, timeout: float = 30.0) -> dict:
    """The first message from the server, in order, for which ``pred(message)`` holds; the
    messages before it are dropped, those after it (same frame) kept for the next call."""
    pending = _pending.setdefault(id(ws), [])
    deadline = time.monotonic() + timeout
    while True:
        while pending:
            message = pending.pop(0)
            if pred(message):
                return message
        left = deadline - time.monotonic()
        if left <= 0:
            raise AssertionError("no such message from the server")
        try:
            pending.extend(decode(ws.recv(timeout=left)))
        except TimeoutError:
            continue


def become_client(ws: ClientConnection) -> None:
    """viser counts a websocket as a client (with notifications) after its first camera."""
    send(
        ws,
        _messages.ViewerCameraMessage(
            wxyz=(1.0, 0.0, 0.0, 0.0),
            position=(0.0, 0.0, 5.0),
            fov=1.0,
            near=0.01,
            far=100.0,
            image_height=480,
            image_width=640,
            look_at=(0.0, 0.0, 0.0),
            up_direction=(0.0, 0.0, 1.0),
        ),
    )
