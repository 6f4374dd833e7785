"""A live view of a running arm: ``pneumarm log live RUN`` follows the runtime's MCAP log
while it is written and republishes every message on a Foxglove WebSocket server (the
Foxglove SDK), so that an operator connects the Foxglove app to ``ws://HOST:PORT`` and
watches the references, measurements, pressures, commands, observer terms, supervisor modes
and events of the cycle that runs (docs/runtime.md, "Live view").

It follows the log rather than serving from inside the runtime so that the 1 kHz cycle keeps
no socket, lock or allocation of the view's, the view shows exactly what the log holds, and
the same command replays a log copied from another machine. The price is latency: the
runtime closes a chunk every 50 cycles, so the view runs about 50 ms behind the arm.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Callable, Iterator

#: How often a follower looks again at a log that has not grown, s.
POLL_S = 0.02
#: How long the server stays up after the log's end with ``exit_at_end``, s: the SDK sends
#: from its own queue, and closing at once could cut the last messages off a client.
LINGER_S = 0.5


class GrowingFile:
    """A file another process is still writing: ``read(n)`` waits until the ``n`` bytes are
    there, so a reader of whole records sees each record once it is complete. Once ``stop``
    is set it returns what there is (a short read, which ends the reader)."""

    def __init__(self, path: Path, stop: threading.Event, poll: float = POLL_S):
        while not path.exists():  # the runtime has not created it yet
            if stop.wait(poll):
                raise FileNotFoundError(f"{path}: no log appeared before the view was stopped")
        self._f = open(path, "rb")
        self._stop, self._poll = stop, poll

    def read(self, n: int = -1) -> bytes:
        if n < 0:
            return self._f.read()
        parts, got = [], 0
        while got < n:
            b = self._f.read(n - got)
            if b:
                parts.append(b)
                got += len(b)
            elif self._stop.wait(self._poll):
                break
        return b"".join(parts)

    def close(self) -> None:
        self._f.close()


def follow(path: Path, stop: threading.Event) -> Iterator:
    """The MCAP records of the log at ``path`` in order (the records inside each chunk, as
    the ``mcap`` package decodes them), waiting for each as the file grows, until the log's
    footer (the run ended) or ``stop``. A log cut short by a crash simply stops growing: the
    follower waits until stopped."""
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader

    f = GrowingFile(path, stop)
    try:
        yield from StreamReader(f, skip_magic=False, emit_chunks=False).records
    except (McapError, EOFError):
        if not stop.is_set():
            raise
    finally:
        f.close()


def serve(path: str | Path, host: str = "127.0.0.1", port: int = 8765, *,
          stop: threading.Event | None = None, exit_at_end: bool = False,
          on_listening: Callable[[int], None] | None = None, progress: dict | None = None) -> dict:
    """Serves the log at ``path`` live on a Foxglove WebSocket server at ``host:port`` (``0``:
    any free port, given to ``on_listening``): every channel of the log under its topic,
    encoding and schema, every message at its log time (``CLOCK_MONOTONIC`` ns, as the
    runtime writes it). Returns at the log's end with ``exit_at_end``, else when ``stop`` is
    set; says how much it served (and keeps saying it in ``progress`` as it goes, for a
    caller that is interrupted)."""
    try:
        import foxglove
    except ImportError:
        raise ValueError("pneumarm log live needs the Foxglove SDK: pip install 'pneumarm[live]'") from None
    from mcap.records import Channel, Footer, Message, Schema

    stop = stop or threading.Event()
    try:
        server = foxglove.start_server(name="pneumarm", host=host, port=port)
    except RuntimeError as exc:  # the SDK's FoxgloveError, e.g. "Failed to bind port"
        raise ValueError(f"--port {port}: cannot listen on {host}:{port} ({exc})") from None
    if on_listening:
        on_listening(server.port)
    out = progress if progress is not None else {}
    out.update(messages=0, topics=[], ended=False)
    schemas, channels = {}, {}
    try:
        for r in follow(Path(path), stop):
            # The summary at the end repeats the schemas and channels: each is served once.
            if isinstance(r, Schema) and r.id not in schemas:
                schemas[r.id] = foxglove.Schema(name=r.name, encoding=r.encoding, data=r.data)
            elif isinstance(r, Channel) and r.id not in channels:
                channels[r.id] = foxglove.Channel(r.topic, message_encoding=r.message_encoding,
                                                  schema=schemas.get(r.schema_id))
                out["topics"] = sorted([*out["topics"], r.topic])
            elif isinstance(r, Message) and r.channel_id in channels:
                channels[r.channel_id].log(r.data, log_time=r.log_time)
                out["messages"] += 1
            elif isinstance(r, Footer):
                out["ended"] = True
        if exit_at_end:
            stop.wait(LINGER_S)
        while not exit_at_end and not stop.wait(0.2):
            pass
    finally:
        server.stop()
    return out


def run(path: Path, host: str, port: int, exit_at_end: bool) -> dict:
    """``pneumarm log live``: :func:`serve` until the log ends (``exit_at_end``) or Ctrl-C
    / SIGTERM, which stop the view and are not an error."""
    progress: dict = {}
    listening = lambda p: print(f"live view of {path} on ws://{host}:{p} (Foxglove: Open connection); "
                                "Ctrl-C stops", flush=True)
    try:
        serve(path, host, port, exit_at_end=exit_at_end, on_listening=listening, progress=progress)
    except KeyboardInterrupt:
        pass
    print(f"served {progress.get('messages', 0)} messages" + (" to the run's end" if progress.get("ended") else ""),
          flush=True)
    return progress
