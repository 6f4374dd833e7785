"""``pneumarm log live`` against a log written while it follows it. What a Foxglove client
receives over the WebSocket, decoded here from the protocol's spec (a binary frame: opcode 1,
the subscription id, the log time, the payload), is the log's: every message written after the
client subscribed, byte for byte, at its log time and in order, including those appended after
the view had reached the end of the file; the log's footer ends the view."""

import json
import struct
import subprocess
import sys
import threading
import time

import pytest
from mcap.writer import CompressionType, Writer
from websockets.sync.client import connect

from pneumarm import live

TOPIC = "/pneumarm/cycle"
SCHEMA = json.dumps({"type": "object", "properties": {"k": {"type": "integer"}}}).encode()


def _message(k: int) -> tuple[bytes, int]:
    """The k-th cycle message and its log time (ns)."""
    return json.dumps({"k": k, "angle": [0.001 * k] * 6}).encode(), 1_000_000_000 + 1_000_000 * k


def test_a_client_receives_what_the_runtime_writes_while_it_runs(tmp_path):
    path = tmp_path / "log.mcap"
    f = open(path, "wb")
    # A chunk per message or so, as the runtime closes one every few cycles.
    w = Writer(f, chunk_size=256, compression=CompressionType.NONE)
    w.start(profile="", library="test")
    channel = w.register_channel(TOPIC, "json", w.register_schema("Cycle", "jsonschema", SCHEMA))
    written: list[tuple[bytes, int]] = []

    def write(k: int) -> None:
        data, t = _message(k)
        w.add_message(channel, log_time=t, data=data, publish_time=t)
        written.append((data, t))
        f.flush()

    for k in range(5):  # before the view starts
        write(k)

    port: list[int] = []
    listening = threading.Event()
    outcome: dict = {}
    stop = threading.Event()
    view = threading.Thread(target=lambda: outcome.update(live.serve(
        path, port=0, stop=stop, on_listening=lambda p: (port.append(p), listening.set()))))
    view.start()
    assert listening.wait(30)

    received: list[tuple[bytes, int]] = []
    first = threading.Event()

    def writer() -> None:
        k = 5
        while not first.is_set() and k < 5000:  # until the client sees its subscription work
            write(k)
            k += 1
            time.sleep(0.01)
        for j in range(k, k + 100):  # the tail, all after the subscription
            write(j)
        w.finish()
        f.close()

    with connect(f"ws://127.0.0.1:{port[0]}", subprotocols=["foxglove.sdk.v1"], open_timeout=30) as ws:
        channel_id = None
        while channel_id is None:
            op = json.loads(ws.recv(timeout=30))
            if op["op"] == "advertise":
                ours = [c for c in op["channels"] if c["topic"] == TOPIC]
                if ours:
                    channel_id = ours[0]["id"]
                    assert (ours[0]["encoding"], ours[0]["schemaName"], ours[0]["schema"].encode()) == \
                           ("json", "Cycle", SCHEMA)
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 3, "channelId": channel_id}]}))
        writing = threading.Thread(target=writer)
        writing.start()
        try:
            deadline = time.monotonic() + 120
            while not (received and not writing.is_alive() and received[-1] == written[-1]):
                assert time.monotonic() < deadline, f"{len(received)} of {len(written)} messages received"
                try:
                    frame = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                if isinstance(frame, str):
                    continue
                opcode, subscription, log_time = struct.unpack_from("<BIQ", frame)
                assert (opcode, subscription) == (1, 3)
                received.append((frame[13:], log_time))
                first.set()
        finally:
            first.set()
            writing.join()
    stop.set()   # the client has it all: a server stopping at the log's end may close first
    view.join(30)
    assert not view.is_alive()
    # No gap, no duplicate, nothing reordered: what arrived is the end of what was written,
    # and it holds the whole tail written after the client's first message.
    assert len(received) >= 100
    assert received == written[-len(received):]
    assert outcome == {"messages": len(written), "topics": [TOPIC], "ended": True}
    # The finished log replayed with --exit-at-end: every message, and it returns by itself.
    assert live.serve(path, port=0, exit_at_end=True) == outcome


def test_a_log_that_never_appears_ends_when_stopped(tmp_path):
    """Started before the runtime, the view waits for the file; stopped, it ends cleanly."""
    stop = threading.Event()
    threading.Timer(0.3, stop.set).start()
    with pytest.raises(FileNotFoundError, match="no log appeared"):
        live.serve(tmp_path / "log.mcap", port=0, stop=stop)


@pytest.mark.parametrize("argv, needle", [
    (["--port", "70000"], "--port: 70000 is outside [0, 65535]"),
    (["--port", "busy"], "cannot listen on 127.0.0.1:"),
])
def test_bad_ports_are_one_line_and_exit_2(tmp_path, argv, needle):
    import socket
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        argv = [a if a != "busy" else str(taken.getsockname()[1]) for a in argv]
        p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "log", "live", str(tmp_path), *argv],
                           capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert needle in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "Traceback" not in p.stderr
