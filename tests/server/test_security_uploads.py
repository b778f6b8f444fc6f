"""Uploads over the limit are cut off while they stream: a raw websocket client uploads to a
real server on 127.0.0.1 the way viser's browser client does (a start, then 512 KB parts)."""

from __future__ import annotations

import time
import uuid

import cv2
import numpy as np
import pytest
from viser import _messages

from tests.server.wsclient import become_client, open_ws, send, wait_for

PART = 512 * 1024


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    from lab.baselines import FrontierAgent
    from lab.server import start
    from lab.session import Session

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LAB_HOME", str(tmp_path_factory.mktemp("lab_home")))
        session = Session(agent=FrontierAgent(10), goals=10, seed=1)
        served = start(session, host="127.0.0.1", port=0)
        yield served
        session.close()
        served.stop()


@pytest.fixture
def ws(lab):
    limit = lab.session.max_upload_bytes
    conn = open_ws(lab.port)
    become_client(conn)
    deadline = time.monotonic() + 30
    while not lab.server.get_clients() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert lab.server.get_clients(), "the raw client never became a viser client"
    yield conn
    conn.close()
    lab.session.max_upload_bytes = limit


def _start(conn, lab, name: str, size: int, parts: int) -> str:
    transfer = str(uuid.uuid4())
    send(
        conn,
        _messages.FileTransferStartUpload(
            source_component_uuid=lab.app.upload._impl.uuid,
            transfer_uuid=transfer,
            filename=name,
            mime_type="application/zip",
            part_count=parts,
            size_bytes=size,
        ),
    )
    return transfer


def _part(conn, lab, transfer: str, index: int, content: bytes) -> None:
    send(
        conn,
        _messages.FileTransferPart(
            source_component_uuid=lab.app.upload._impl.uuid,
            transfer_uuid=transfer,
            part_index=index,
            content=content,
        ),
    )


def _buffered(lab, transfer: str) -> int | None:
    state = lab.server.gui._current_file_upload_states.get(transfer)
    return None if state is None else state["transferred_bytes"]


def _refusal_seen(conn, transfer: str) -> str:
    """The browser hears: transfer over (button usable again), progress hidden, one red notice."""
    seen = []
    note = wait_for(
        conn, lambda m: seen.append(m) or m["type"] == "NotificationShowMessage", timeout=30
    )
    acks = [
        m for m in seen if m["type"] == "FileTransferPartAck" and m["transfer_uuid"] == transfer
    ]
    assert acks and acks[-1]["transferred_bytes"] == acks[-1]["total_bytes"]
    assert {"type": "RemoveNotificationMessage", "uuid": f"upload-{transfer}"} in seen
    assert note["props"]["title"] == "Upload refused" and note["props"]["color"] == "red"
    return note["props"]["body"]


def _settled(conn, lab) -> None:
    """Every message sent before now has been handled (handlers run in order on one loop)."""
    probe = _start(conn, lab, "probe.zip", 10, 1)
    deadline = time.monotonic() + 30
    while _buffered(lab, probe) is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert _buffered(lab, probe) == 0
    lab.server.gui._current_file_upload_states.pop(probe)


def test_a_300_mb_upload_is_refused_at_its_start(lab, ws):
    transfer = _start(ws, lab, "huge.zip", 300 * 2**20, 600)
    body = _refusal_seen(ws, transfer)
    assert body == "'huge.zip' is 300.0 MB, over the 50 MB limit"
    for i in range(4):  # the browser streams on regardless: nothing of it is kept
        _part(ws, lab, transfer, i, b"\0" * PART)
    _settled(ws, lab)
    assert _buffered(lab, transfer) is None
    assert lab.uploads.refused[-1] == (transfer, body)


def test_an_upload_sending_more_than_it_declared_is_cut_off_at_that_part(lab, ws):
    transfer = _start(ws, lab, "liar.zip", 2**20, 600)  # 1 MB, but 600 parts may follow
    _part(ws, lab, transfer, 0, b"\0" * PART)
    _part(ws, lab, transfer, 1, b"\0" * PART)
    _settled(ws, lab)
    assert _buffered(lab, transfer) == 2 * PART  # exactly its declared size so far: kept
    _part(ws, lab, transfer, 2, b"\0" * PART)
    assert "'liar.zip' sent more than the 1.0 MB it declared" == _refusal_seen(ws, transfer)
    for i in range(3, 8):
        _part(ws, lab, transfer, i, b"\0" * PART)
    _settled(ws, lab)
    assert _buffered(lab, transfer) is None


def test_uploads_in_flight_together_share_the_limit(lab, ws):
    lab.session.max_upload_bytes = 2 * 2**20
    a = _start(ws, lab, "a.zip", 3 * PART, 3)
    b = _start(ws, lab, "b.zip", 4 * PART, 4)  # each within the limit, not both together
    for i in range(2):
        _part(ws, lab, a, i, b"\0" * PART)
    _part(ws, lab, b, 0, b"\0" * PART)
    _settled(ws, lab)
    assert (_buffered(lab, a), _buffered(lab, b)) == (2 * PART, PART)  # 1.5 MB in flight
    _part(ws, lab, b, 1, b"\0" * PART)  # 2 MB: at the limit, not over it
    _part(ws, lab, b, 2, b"\0" * PART)  # 2.5 MB
    body = _refusal_seen(ws, b)
    assert body == "uploads in progress passed the 2 MB limit at 'b.zip'"
    assert _buffered(lab, a) == 2 * PART  # the other upload goes on


def test_an_upload_within_the_limit_still_imports(lab, ws):
    img = np.full((80, 120), 255, np.uint8)
    cv2.rectangle(img, (0, 0), (119, 79), 0, 3)
    data = cv2.imencode(".png", img)[1].tobytes()
    transfer = _start(ws, lab, "hall.png", len(data), 1)
    _part(ws, lab, transfer, 0, data)
    note = wait_for(ws, lambda m: m["type"] == "NotificationShowMessage", timeout=120)
    assert note["props"]["title"] == "Scene imported", note["props"]
    assert lab.session.scene.name == "hall"
    assert all(t != transfer for t, _ in lab.uploads.refused)


def test_a_negative_size_is_refused_as_such(lab, ws):
    transfer = _start(ws, lab, "neg.zip", -1, 1)
    assert _refusal_seen(ws, transfer) == "'neg.zip' declares a negative size"


def test_all_clients_uploading_at_once_share_the_server_budget(lab, ws, monkeypatch):
    import lab.server.upload_limit as ul

    monkeypatch.setattr(ul, "SERVER_IN_FLIGHT_BYTES", 3 * PART)
    other = open_ws(lab.port)  # a second connection, each within its own limit
    try:
        become_client(other)
        a = _start(ws, lab, "a.zip", 4 * PART, 4)
        b = _start(other, lab, "b.zip", 4 * PART, 4)
        for i in range(2):
            _part(ws, lab, a, i, b"\0" * PART)
        _part(other, lab, b, 0, b"\0" * PART)  # 3 parts in flight: at the budget
        _settled(ws, lab)
        assert (_buffered(lab, a), _buffered(lab, b)) == (2 * PART, PART)
        _part(other, lab, b, 1, b"\0" * PART)  # one more, from either client: over it
        body = _refusal_seen(other, b)
        assert body.startswith("the server is receiving 2.0 MB of uploads at once"), body
        assert _buffered(lab, a) == 2 * PART
    finally:
        other.close()
