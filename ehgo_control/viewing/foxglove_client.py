"""A Foxglove WebSocket client (the foxglove.sdk.v1 subprotocol) that subscribes to every channel.

What Foxglove's app does on connecting, for the tests and the soak benchmark: it reads the
server's advertisements, subscribes to each channel once, and keeps each channel's first payload
and its message count. Messages are opcode 1 binary frames: subscription id (u32), log time (u64),
then the payload (here the ROS 2 CDR bytes foxglove_live serves).

foxglove-sdk's server (rust/foxglove/src/websocket/connected_client.rs, advertise_channels) sends
an advertisement before it adds the channels to the client's map; a client that answers at once
can be told "Unknown channel ID: N" for a channel it was just offered. This client subscribes
again to such a channel, RETRY_S apart (the server's map may be filled only after the client's next
few messages), up to RESUBSCRIBE times, and records an error past that.
"""

from __future__ import annotations

import json
import struct
import threading
import time
from collections import Counter
from typing import Any, cast

RESUBSCRIBE = 200
RETRY_S = 0.01  # 20 immediate retries were once all refused in a quiet suite run: a 2 s window instead
UNKNOWN = "Unknown channel ID: "


class FoxgloveClient(threading.Thread):
    """Connects to ws://127.0.0.1:`port`, subscribes to everything advertised, until `stop` is set."""

    def __init__(self, port: int, host: str = "127.0.0.1") -> None:
        super().__init__(daemon=True)
        self.url = f"ws://{host}:{port}"
        self.channels: dict[int, dict] = {}
        self.first: dict[str, bytes] = {}
        self.counts: Counter[str] = Counter()
        self.server_info: dict = {}
        self.stop = threading.Event()
        self.error: BaseException | None = None

    def run(self) -> None:
        from websockets.sync.client import connect

        try:
            with connect(self.url, subprotocols=[cast(Any, "foxglove.sdk.v1")], open_timeout=10, max_size=None,
                         ping_interval=None) as ws:  # no keepalive: a busy host's late pong is no error
                subscribed: dict[int, str] = {}
                retries: Counter[int] = Counter()

                def subscribe(ids: list[int]) -> None:
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": i} for i in ids]}))

                while not self.stop.is_set():
                    try:
                        msg = ws.recv(timeout=0.2)
                    except TimeoutError:
                        continue
                    if isinstance(msg, str):
                        op = json.loads(msg)
                        if op["op"] == "serverInfo":
                            self.server_info = op
                        elif op["op"] == "advertise":
                            new = [c for c in op["channels"] if c["id"] not in self.channels]
                            self.channels.update({c["id"]: c for c in new})
                            subscribed.update({c["id"]: c["topic"] for c in new})
                            subscribe([c["id"] for c in new])
                        elif op["op"] == "unadvertise":
                            for i in op["channelIds"]:
                                self.channels.pop(i, None)
                        elif op["op"] == "status" and str(op.get("message", "")).startswith(UNKNOWN):
                            cid = int(op["message"][len(UNKNOWN):])
                            retries[cid] += 1
                            if cid not in self.channels:
                                continue  # unadvertised since
                            if retries[cid] > RESUBSCRIBE:
                                raise RuntimeError(f"the server kept refusing channel {cid}: {op['message']}")
                            time.sleep(RETRY_S)
                            subscribe([cid])
                    elif msg[0] == 1:
                        (sub,) = struct.unpack_from("<I", msg, 1)
                        topic = subscribed[sub]
                        self.first.setdefault(topic, bytes(msg[13:]))
                        self.counts[topic] += 1
        except BaseException as exc:
            self.error = exc

    def topics(self) -> set[str]:
        return {c["topic"] for c in self.channels.values()}
