"""A jax.distributed cluster's processes: joining, liveness, failures, results to process 0
(for `search --distributed`: `searcher.distributed`; for `continue` and `simulate --grid`:
`distributed.gather`).

JAX's multi-controller runtime (`jax.distributed`) has process 0 host a coordination
service that every process connects to; its key-value store is what the processes here
exchange through (no collective: a dead peer can never leave a collective waiting, the
arrays may have any shape, and only process 0 receives them).  What the runtime leaves to
us, and what this module adds:

- Joining (`join`, `distributed.join`): a port in use, an unreachable coordinator or a
  process that never joins is one line (exit 2 for the last: the join cannot be
  interrupted), not the runtime's abort.
- Liveness.  The service runs in recoverable mode (`jax_enable_recoverability`), so a
  process that dies does not abort the others from inside the runtime; every process but 0
  writes a heartbeat key every `HEARTBEAT_S` seconds, and process 0 calls a process lost
  (`PeerLost`) once its heartbeat is `timeout_s` old (`Cluster.check`, between chunks, at
  most once per `CHECK_S`, and while it waits for results).  A process that fails posts
  its one-line message for process 0; when process 0 fails it posts one for the others,
  whose heartbeat threads see it within a second and end them (one line, exit 1), even
  mid-compile.  When process 0 itself dies, the runtime ends the others at once (its own
  fatal message: "the JAX distributed service detected fatal errors ... another task
  died").
- Leaving.  The others shut down their runtime client when done; process 0 waits (at most
  `timeout_s`) until they have, so that its exit never aborts one of them mid-shutdown.

Keys (all under `jaxbrach-search/`): `status/alive/I` (heartbeat count), `status/failed/I`
(message), `status/definition/I` (what process I searches), `status/done/I` (its result's
header: rows, pieces, timings), `result/I/K` (piece K of its result, an .npz), `abort`.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import threading
import time

import numpy as np

from .join import DEFAULT_TIMEOUT_S as DEFAULT_TIMEOUT_S
from .join import MESSAGE_PREFIX as MESSAGE_PREFIX
from .join import ClusterError as ClusterError
from .join import ClusterSpec as ClusterSpec
from .join import initialize
from .join import parse_address as parse_address
from .join import resolve_cluster as resolve_cluster

HEARTBEAT_S = 1.0  # every process but 0 writes its heartbeat this often
CHECK_S = 1.0  # `Cluster.check` looks at the cluster at most this often
POLL_S = 0.2  # process 0's wait for results: between looks
PIECE_BYTES = 32 * 2**20  # a result goes to process 0 in pieces of at most this size
_ROOT = "jaxbrach-search"
_STATUS = f"{_ROOT}/status/"


class PeerLost(RuntimeError):
    """A process died, stopped answering or failed mid-run (one line)."""


def share(n: int, process_id: int, num_processes: int) -> np.ndarray:
    """The rows of n items (guesses, files, grid points) that process `process_id` of
    `num_processes` runs: process_id, process_id + num_processes, ... (interleaved, so that
    the shares cost alike: neighbouring items of a grid cost alike, far ones do not)."""
    return np.arange(process_id, n, num_processes)


def join(spec: ClusterSpec) -> Cluster:
    """Join the cluster (`jax.distributed.initialize`, through `cluster_join.initialize`):
    before any JAX computation in this process.  ClusterError (one line) when process 0's
    port is taken or the coordinator cannot be reached in time; a join that does not
    complete in time ends the process (exit 2, one line on stderr).  On CPU the processes
    get gloo collectives."""
    initialize(spec)
    return Cluster(spec)


def _runtime_error() -> type[Exception]:
    import jax

    return jax.errors.JaxRuntimeError


def _try_get(client, key: str) -> str | None:
    """The value at `key`, None while there is none."""
    try:
        return client.key_value_try_get(key)
    except _runtime_error() as e:
        if str(e).startswith("NOT_FOUND"):
            return None
        raise


def _encode(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _decode(data: bytes) -> dict:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


class Cluster:
    """This process's place in a joined cluster (`join`): liveness, failures, results."""

    def __init__(self, spec: ClusterSpec):
        from jax._src import distributed

        self.spec = spec
        self.job = "search"  # what the processes run, in messages ("continuation", ...)
        self.process_id, self.num_processes = spec.process_id, spec.num_processes
        self.client = distributed.global_state.client
        self._next_check = 0.0
        now = time.monotonic()
        self._heard = {w: (None, now) for w in self.others}  # worker -> (beat, when it changed)
        self._definition: str | None = None
        self._lost: set[int] = set()  # processes known dead: not waited for on leaving
        self._stop = threading.Event()
        self._beater = None
        if not self.is_main:
            self._beater = threading.Thread(target=self._beat, daemon=True)
            self._beater.start()

    @property
    def is_main(self) -> bool:
        return self.process_id == 0

    @property
    def others(self) -> list[int]:
        return list(range(1, self.num_processes)) if self.is_main else []

    def _key(self, kind: str, w: int | None = None) -> str:
        return f"{_STATUS}{kind}/{self.process_id if w is None else w}"

    def _beat(self) -> None:
        """Another process's heartbeat thread: its count every HEARTBEAT_S, and a look for
        process 0's failure message (then `_stop_now`: at once, even mid-compile)."""
        count = 0
        while True:
            count += 1
            try:
                self.client.key_value_set(self._key("alive"), str(count), allow_overwrite=True)
                abort = _try_get(self.client, f"{_ROOT}/abort")
            except _runtime_error() as e:  # process 0 is gone: the runtime ends this one
                print(f"jaxbrach: heartbeat stopped ({str(e).split(':')[0]})", file=sys.stderr)
                return
            if abort is not None and not self._stop.is_set():
                self._stop_now(f"process 0 stopped the {self.job}: {abort}")
            if self._stop.wait(HEARTBEAT_S):
                return

    def _stop_now(self, message: str) -> None:
        """End this process (another than 0): one line on stderr, the runtime client shut
        down (so that process 0 need not wait for it), exit 1.  The main thread may be deep
        in a compile; process 0 is about to leave, and its exit would abort this one."""
        import jax

        os.write(2, f"{MESSAGE_PREFIX}{message}\n".encode())
        try:
            jax.distributed.shutdown()
        finally:
            os._exit(1)

    def _status(self) -> dict[str, str]:
        return dict(self.client.key_value_dir_get(_STATUS))

    # ------------------------------------------------------------- agreement
    def agree(self, definition: str) -> None:
        """Check that every process runs the same job (`definition`: a digest of it).
        The others compare with process 0's (waiting for it at most the timeout);
        process 0 compares theirs as they appear (`check`)."""
        self._definition = definition
        self.client.key_value_set(self._key("definition"), definition)
        if self.is_main:
            return
        key = self._key("definition", 0)
        deadline = time.monotonic() + self.spec.timeout_s
        while True:
            try:
                main = self.client.blocking_key_value_get(key, int(CHECK_S * 1000))
                break
            except _runtime_error() as e:  # DEADLINE_EXCEEDED: not yet; retried
                if not str(e).startswith("DEADLINE_EXCEEDED"):
                    raise
                if time.monotonic() > deadline:
                    raise PeerLost(
                        f"process 0 did not start its {self.job} within {self.spec.timeout_s:.0f} s"
                    ) from None
        if main != definition:
            raise ClusterError(
                f"process {self.process_id} was given another {self.job} than process 0 "
                "(different arguments or inputs): give every process the same command"
            )

    # ------------------------------------------------------------- liveness
    def check(self, force: bool = False) -> None:
        """Process 0: raise PeerLost (or ClusterError) if a process failed, was given another
        search or fell silent for `timeout_s`.  Looks at most once per CHECK_S.  (The others
        learn of process 0's failure in their heartbeat thread, `_beat`.)"""
        now = time.monotonic()
        if not self.is_main or (not force and now < self._next_check):
            return
        self._next_check = now + CHECK_S
        self._check_others(self._status(), now)

    def _check_others(self, status: dict[str, str], now: float) -> None:
        for w in self.others:
            failed = status.get(self._key("failed", w))
            if failed is not None:
                raise PeerLost(f"process {w} of {self.num_processes} stopped: {failed}")
            theirs = status.get(self._key("definition", w))
            if theirs is not None and self._definition and theirs != self._definition:
                raise ClusterError(
                    f"process {w} was given another {self.job} than process 0 (different "
                    "arguments or inputs): give every process the same command"
                )
            if self._key("done", w) in status:
                continue
            beat = status.get(self._key("alive", w))
            last, since = self._heard[w]
            if beat != last:
                self._heard[w] = (beat, now)
            elif now - since > self.spec.timeout_s:
                self._lost.add(w)
                raise PeerLost(
                    f"process {w} of {self.num_processes} fell silent (no heartbeat for "
                    f"{now - since:.0f} s): it died or its host is unreachable; stopping "
                    "(--cluster-timeout S waits longer)"
                )

    # --------------------------------------------------------------- results
    def send(self, arrays: dict, meta: dict) -> None:
        """Another process: hand `arrays` (name -> array) and `meta` (JSON) to process 0."""
        data = _encode(arrays)
        pieces = [data[i : i + PIECE_BYTES] for i in range(0, len(data), PIECE_BYTES)] or [b""]
        for k, piece in enumerate(pieces):
            self.client.key_value_set_bytes(f"{_ROOT}/result/{self.process_id}/{k}", piece)
        header = dict(meta, pieces=len(pieces), bytes=len(data))
        self.client.key_value_set(self._key("done"), json.dumps(header))

    def gather(self) -> dict[int, tuple[dict, dict]]:
        """Process 0: every other process's (arrays, meta), waiting for them (PeerLost if
        one fails or falls silent); their keys are deleted as they are read."""
        out: dict[int, tuple[dict, dict]] = {}
        while len(out) < len(self.others):
            status = self._status()
            for w in self.others:
                if w not in out and (header := status.get(self._key("done", w))) is not None:
                    out[w] = self._receive(w, json.loads(header))
            if len(out) < len(self.others):
                self._check_others(status, time.monotonic())
                time.sleep(POLL_S)
        return out

    def _receive(self, w: int, header: dict) -> tuple[dict, dict]:
        parts = []
        for k in range(header["pieces"]):
            key = f"{_ROOT}/result/{w}/{k}"
            parts.append(self.client.blocking_key_value_get_bytes(key, 1000))
            self.client.key_value_delete(key)
        data = b"".join(parts)
        if len(data) != header["bytes"]:
            raise PeerLost(f"process {w}'s result arrived incomplete ({len(data)} bytes)")
        return _decode(data), header

    # --------------------------------------------------------------- leaving
    @contextlib.contextmanager
    def session(self):
        """Run a distributed job: on a failure inside, tell the others (process 0: all of
        them; another process: process 0) with a one-line message; on leaving, always
        `leave`."""
        try:
            yield self
        except BaseException as e:
            self._post_failure(e)
            raise
        finally:
            self.leave()

    def _post_failure(self, e: BaseException) -> None:
        text = " ".join(str(e).split()) or type(e).__name__
        if isinstance(e, KeyboardInterrupt):
            text = "interrupted"
        try:
            if self.is_main:
                self.client.key_value_set(f"{_ROOT}/abort", text, allow_overwrite=True)
            else:
                self.client.key_value_set(self._key("failed"), text, allow_overwrite=True)
        except _runtime_error() as err:  # the coordinator is gone: nobody to tell
            print(
                f"jaxbrach: could not tell the cluster ({str(err).split(':')[0]})", file=sys.stderr
            )

    def leave(self) -> None:
        """Another process: stop the heartbeat, shut the runtime client down.  Process 0:
        wait (at most timeout_s) until the others have, then shut down the service."""
        import jax

        if self._stop.is_set():
            return
        self._stop.set()
        if self._beater is not None:
            self._beater.join()
            jax.distributed.shutdown()
            return
        waited = [w for w in self.others if w not in self._lost]
        if waited and not self._wait_gone(waited):
            return  # one is stuck: exiting ends it (the runtime's message, there)
        jax.distributed.shutdown()

    def _wait_gone(self, processes: list[int]) -> bool:
        """Process 0: True once `processes` have shut down or died (the runtime's live-node
        query waits for every live one of them), False after timeout_s."""
        done = threading.Event()

        def wait():
            try:
                self.client.get_live_nodes([0, *processes])
            except _runtime_error() as e:  # reported; process 0 exits all the same
                print(f"jaxbrach: waiting for the cluster to leave: {e}", file=sys.stderr)
            done.set()

        threading.Thread(target=wait, daemon=True).start()
        return done.wait(self.spec.timeout_s)
