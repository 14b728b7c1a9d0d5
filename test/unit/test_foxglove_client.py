"""The Foxglove test client against a server that refuses a subscription it just advertised.

foxglove-sdk's server sends an advertisement before it adds the channel to the client's map, so a
prompt subscription can be refused ("Unknown channel ID: N"); the client subscribes again.
"""

from __future__ import annotations

import json
import struct
import threading
import time

from websockets.sync.server import ServerConnection, serve

from ehgo_control.viewing.foxglove_client import RESUBSCRIBE, FoxgloveClient

CHANNEL = {"id": 7, "topic": "/qarm/extra_topic", "encoding": "cdr", "schemaName": "std_msgs/msg/String",
           "schema": "string data", "schemaEncoding": "ros2msg"}


def _server(refusals: int, subscribes: list[dict]) -> tuple[object, int]:
    def handler(ws: ServerConnection) -> None:
        ws.send(json.dumps({"op": "serverInfo", "name": "fake"}))
        ws.send(json.dumps({"op": "advertise", "channels": [CHANNEL]}))
        for raw in ws:
            op = json.loads(raw)
            subscribes.append(op)
            if len(subscribes) <= refusals:
                ws.send(json.dumps({"op": "status", "level": 2, "message": f"Unknown channel ID: {CHANNEL['id']}"}))
                continue
            sub = op["subscriptions"][0]["id"]
            ws.send(struct.pack("<BIQ", 1, sub, 1) + b"hello")

    server = serve(handler, "127.0.0.1", 0, subprotocols=["foxglove.sdk.v1"])  # type: ignore[list-item]
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, server.socket.getsockname()[1]


def _run(refusals: int) -> tuple[FoxgloveClient, list[dict]]:
    subscribes: list[dict] = []
    server, port = _server(refusals, subscribes)
    client = FoxgloveClient(port)
    client.start()
    try:
        end = time.monotonic() + 30
        while not (client.first or client.error is not None) and time.monotonic() < end:
            client.join(0.05)
    finally:
        client.stop.set()
        client.join(5)
        server.shutdown()  # type: ignore[attr-defined]
    return client, subscribes


def test_a_refused_subscription_to_an_advertised_channel_is_made_again() -> None:
    client, subscribes = _run(refusals=2)
    assert client.error is None, client.error
    assert len(subscribes) == 3 and all(s["subscriptions"] == [{"id": 7, "channelId": 7}] for s in subscribes)
    assert client.first == {"/qarm/extra_topic": b"hello"}


def test_a_server_that_keeps_refusing_is_an_error_not_a_silent_gap() -> None:
    client, subscribes = _run(refusals=10 * RESUBSCRIBE)
    assert len(subscribes) == RESUBSCRIBE + 1
    assert isinstance(client.error, RuntimeError) and "kept refusing channel 7" in str(client.error)
    assert client.first == {}
