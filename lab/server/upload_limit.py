"""Uploads over the limit are cut off while they stream, not after they are buffered.

viser's client sends a file as a `FileTransferStartUpload` (declaring its size) and then
512 KB `FileTransferPart` messages, all without waiting; viser keeps every part until the
last one arrives. These handlers run right after viser's own on the server's event loop:
a transfer that declares more than the limit is dropped at its start, and one whose parts
pass its declared size, or the client's in-flight total passes the limit, or every client's
together passes the server's budget, is dropped at that part. Later parts then find no
transfer and are discarded by viser as they come in.

The browser is then told the transfer is over (a final ack, which re-enables its upload
button), its progress notification is hidden, and ``refuse(client_id, text)`` tells the user.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import viser
from viser import _messages

from lab.limits import MAX_UPLOADS_IN_FLIGHT_BYTES

log = logging.getLogger(__name__)


def _mb(n: int) -> str:
    return f"{n / 2**20:.1f} MB"


# All uploads streaming at once, from every client together: a per-client limit alone lets
# many connections buffer many limits' worth between them.
SERVER_IN_FLIGHT_BYTES = MAX_UPLOADS_IN_FLIGHT_BYTES


class UploadLimit:
    """Cut-off of ``server.gui``'s uploads at ``max_bytes()`` (read at every message, so the
    session's limit may change while the server runs)."""

    def __init__(
        self,
        server: viser.ViserServer,
        max_bytes: Callable[[], int],
        refuse: Callable[[int, str], None],
    ):
        self.server = server
        self.max_bytes = max_bytes
        self.refuse = refuse
        self.refused: list[tuple[str, str]] = []  # (transfer uuid, text), newest last
        # viser's upload bookkeeping: transfer uuid -> state with client_id, filename,
        # total_bytes, transferred_bytes, parts
        self._states = server.gui._current_file_upload_states
        interface = server.gui._websock_interface
        # appended, so they run after viser's handlers for the same message
        interface.register_handler(_messages.FileTransferStartUpload, self._on_start)
        interface.register_handler(_messages.FileTransferPart, self._on_part)

    def _on_start(self, client_id: int, message: _messages.FileTransferStartUpload) -> None:
        state = self._states.get(message.transfer_uuid)
        if state is None:
            return  # not for an upload button of ours (viser ignored it too)
        limit = self.max_bytes()
        name = str(message.filename)[:80]
        if message.size_bytes < 0:
            text = f"{name!r} declares a negative size"
        elif message.size_bytes > limit:
            text = (f"{name!r} is {_mb(message.size_bytes)}, over the "
                    f"{limit / 2**20:.0f} MB limit")
        else:
            return
        self._cut(client_id, message.transfer_uuid, message.source_component_uuid, text)

    def _on_part(self, client_id: int, message: _messages.FileTransferPart) -> None:
        state = self._states.get(message.transfer_uuid)
        if state is None:
            return  # finished (viser popped it), cut off already, or never started
        limit = self.max_bytes()
        states = list(self._states.values())
        everyone = sum(s["transferred_bytes"] for s in states)
        in_flight = sum(s["transferred_bytes"] for s in states if s["client_id"] == client_id)
        name = str(state["filename"])[:80]
        if state["transferred_bytes"] > state["total_bytes"]:
            text = f"{name!r} sent more than the {_mb(state['total_bytes'])} it declared"
        elif in_flight > limit:
            text = f"uploads in progress passed the {limit / 2**20:.0f} MB limit at {name!r}"
        elif everyone > SERVER_IN_FLIGHT_BYTES:
            text = (f"the server is receiving {_mb(everyone)} of uploads at once (at most "
                    f"{_mb(SERVER_IN_FLIGHT_BYTES)}): {name!r} is refused, try again later")
        else:
            return
        self._cut(client_id, message.transfer_uuid, message.source_component_uuid, text)

    def _cut(self, client_id: int, transfer_uuid: str, button: str | None, text: str) -> None:
        state = self._states.pop(transfer_uuid, None)  # frees the parts buffered so far
        if state is None:
            return
        self.refused.append((transfer_uuid, text))
        log.info("lab server: upload refused: %s", text)
        client = self.server.get_clients().get(client_id)
        if client is not None:
            total = max(int(state["total_bytes"]), 0)
            conn = client._websock_connection
            # "all bytes acknowledged" ends the transfer in the browser: its button works again
            conn.queue_message(
                _messages.FileTransferPartAck(
                    source_component_uuid=button,
                    transfer_uuid=transfer_uuid,
                    transferred_bytes=total,
                    total_bytes=total,
                )
            )
            # the browser's own "Uploading..." notification is named after the transfer
            conn.queue_message(_messages.RemoveNotificationMessage(uuid=f"upload-{transfer_uuid}"))
        try:
            self.refuse(client_id, text)
        except Exception:  # telling the user must not break the server's event loop
            log.exception("upload refusal notice failed")
