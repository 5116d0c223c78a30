"""A Foxglove WebSocket client for the live-view tests (the `websockets` package).

It speaks the Foxglove WebSocket protocol as the Foxglove app does: JSON `serverInfo` and
`advertise` from the server, a `subscribe` for each advertised channel, then binary
message-data frames (opcode 0x01, subscription id u32 LE, log time u64 LE, payload).
foxglove-sdk 0.30 serves it under the subprotocol name `foxglove.sdk.v1` (the ops and
frames of the protocol's `foxglove.websocket.v1`; it refuses that older name, HTTP 400).

    client = ViewClient(port).start()       # connects (retrying) on a thread of its own
    ...                                     # the job runs
    client.stop(); client.counts            # {topic: messages received}

`stall_after=topics`: once subscribed to those, the client reads nothing more, through a
4 KB socket receive buffer: a busy client whose queue in the server fills up.
"""
from __future__ import annotations

import asyncio
import json
import socket
import struct
import threading
import time

SUBPROTOCOLS = ['foxglove.sdk.v1']
MESSAGE_DATA = 0x01


class ViewClient:
    def __init__(self, port: int, host: str = '127.0.0.1', connect_timeout_s: float = 120.0,
                 stall_after=None):
        self.host, self.port = host, port
        self.url = f'ws://{host}:{port}'
        self.connect_timeout_s = connect_timeout_s
        self.stall_after = set(stall_after) if stall_after is not None else None
        self.stalled = False
        self.channels = {}                 # channel id -> advertised channel (JSON)
        self.counts = {}                   # topic -> messages received
        self.first = {}                    # topic -> first payload
        self.last_s = {}                   # topic -> time.monotonic() of its last message
        self.server_info = None
        self.statuses = []                 # the server's status messages (errors, warnings)
        self.error = None
        self.connected = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> ViewClient:
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 10.0) -> None:
        self._stop.set()
        self._thread.join(timeout_s)

    def _run(self) -> None:
        try:
            asyncio.run(self._session())
        except Exception as exc:           # reported by the test, not lost in the thread
            self.error = repr(exc)

    async def _connect(self):
        import websockets
        deadline = time.monotonic() + self.connect_timeout_s
        while not self._stop.is_set():
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            if self.stall_after is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            try:
                sock.connect((self.host, self.port))
                return await websockets.connect(self.url, sock=sock, subprotocols=SUBPROTOCOLS,
                                                max_queue=1 if self.stall_after else 64,
                                                max_size=None)
            except OSError:
                sock.close()
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.2)
        return None

    async def _session(self) -> None:
        import websockets
        ws = await self._connect()
        if ws is None:
            return
        self.connected.set()
        subscription_topic = {}
        try:
            while not self._stop.is_set():
                if self.stall_after is not None and self.stall_after <= set(
                        subscription_topic.values()):
                    self.stalled = True
                    await asyncio.sleep(0.1)          # subscribed: now read nothing at all
                    continue
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.2)
                except asyncio.TimeoutError:
                    continue
                except websockets.ConnectionClosed:
                    break                             # the server stopped (the job is over)
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg['op'] == 'serverInfo':
                        self.server_info = msg
                    elif msg['op'] == 'status':
                        self.statuses.append(msg.get('message'))
                    elif msg['op'] == 'advertise':
                        new = []
                        for channel in msg['channels']:
                            self.channels[channel['id']] = channel
                            subscription_topic[channel['id']] = channel['topic']
                            new.append({'id': channel['id'], 'channelId': channel['id']})
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': new}))
                elif frame[0] == MESSAGE_DATA:
                    sub_id, _log_time_ns = struct.unpack_from('<IQ', frame, 1)
                    topic = subscription_topic.get(sub_id, f'?{sub_id}')
                    self.counts[topic] = self.counts.get(topic, 0) + 1
                    self.first.setdefault(topic, bytes(frame[13:]))
                    self.last_s[topic] = time.monotonic()
        finally:
            await ws.close()
