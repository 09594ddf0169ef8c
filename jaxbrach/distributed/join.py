"""Joining a jax.distributed cluster without the runtime's aborts (`distributed.cluster`).

The runtime aborts the process (a fatal log and a stack trace, or a crash) when the
coordinator's port is taken or the join times out, so `initialize` checks first: process 0
that the port is free, the others that the coordinator answers (ClusterError, one line);
a join that does not complete within the timeout ends the process with one line, exit 2
(`_join_watchdog`: a Python thread, as the join itself cannot be interrupted).
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import os
import socket
import sys
import threading
import time

DEFAULT_TIMEOUT_S = 60.0  # join, and the silence after which a process counts as lost
MIN_RUNTIME_HEARTBEAT_S = 10  # the runtime's own heartbeat timeout (host gone), at least
RUNTIME_GRACE_S = 30  # the runtime's join timeout is ours plus this (ours fires first)
PROBE_S = 0.5  # a process waiting for the coordinator to answer: between tries
MESSAGE_PREFIX = "jaxbrach: error: --distributed: "  # of the lines printed from a thread


class ClusterError(RuntimeError):
    """The cluster cannot be joined or runs different searches (bad input: one line)."""


@dataclasses.dataclass(frozen=True)
class ClusterSpec:
    """Where and as whom to join: coordinator "HOST:PORT", the process count and this
    process's id (0 .. num_processes - 1), the local devices to use (None: all) and the
    timeout in seconds (join; silence before a process counts as lost)."""

    coordinator: str
    num_processes: int
    process_id: int
    local_device_ids: tuple[int, ...] | None = None
    timeout_s: float = DEFAULT_TIMEOUT_S


def parse_address(text: str) -> tuple[str, int]:
    """(host, port) of "HOST:PORT" ("[::1]:PORT" for an IPv6 address)."""
    host, sep, port = str(text).rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ClusterError(f"--coordinator takes HOST:PORT (port 1-65535), got {text!r}")
    return host, int(port)


def resolve_cluster(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    timeout_s: float = DEFAULT_TIMEOUT_S,
) -> ClusterSpec:
    """The cluster to join: the values given, the rest from JAX's cluster detection (SLURM,
    Open MPI, ...; and $JAX_COORDINATOR_ADDRESS).  ClusterError when something is missing
    or out of range."""
    if not timeout_s > 0:
        raise ClusterError(f"--cluster-timeout must be > 0 s, got {timeout_s}")
    coordinator = coordinator or os.environ.get("JAX_COORDINATOR_ADDRESS")
    local_ids = None
    if None in (coordinator, num_processes, process_id):
        from jax._src.clusters import ClusterEnv  # jax's detection (pinned: jax 0.10)

        coordinator, num_processes, process_id, local_ids = (
            ClusterEnv.auto_detect_unset_distributed_params(
                coordinator, num_processes, process_id, None, None, int(timeout_s)
            )
        )
    missing = [
        flag
        for flag, value in (
            ("--coordinator HOST:PORT", coordinator),
            ("--num-processes N", num_processes),
            ("--process-id I", process_id),
        )
        if value is None
    ]
    if missing:
        raise ClusterError(
            "--distributed: no cluster detected (SLURM, Open MPI, ...) to say "
            + ", ".join(missing)
            + "; give them"
        )
    parse_address(coordinator)
    if not 1 <= num_processes or not 0 <= process_id < num_processes:
        raise ClusterError(
            f"--process-id must be in 0..N-1 for --num-processes N >= 1, got process "
            f"{process_id} of {num_processes}"
        )
    ids = None if local_ids is None else tuple(int(i) for i in local_ids)
    return ClusterSpec(coordinator, int(num_processes), int(process_id), ids, float(timeout_s))


def _bind_once(family, addr) -> None:
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # TIME_WAIT is fine
        if family == socket.AF_INET6:
            s.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 0)  # IPv4 too
        s.bind(addr)


def _check_port_free(port: int) -> None:
    """Process 0: the coordinator's port is free (the runtime would crash on a taken one):
    bound where the runtime binds it, [::] (every address, IPv4 too) or
    $JAX_COORDINATOR_BIND_ADDRESS; without IPv6, 0.0.0.0."""
    bind = os.environ.get("JAX_COORDINATOR_BIND_ADDRESS")
    if bind:
        host, port = parse_address(bind)
        tries = [(socket.AF_INET6 if ":" in host else socket.AF_INET, (host, port))]
    else:
        tries = [(socket.AF_INET6, ("::", port)), (socket.AF_INET, ("0.0.0.0", port))]
    for family, addr in tries:
        try:
            _bind_once(family, addr)
            return
        except OSError as e:
            if e.errno in (errno.EAFNOSUPPORT, errno.EADDRNOTAVAIL) and family != tries[-1][0]:
                continue  # no IPv6 here: the runtime binds IPv4 then
            raise ClusterError(
                f"--distributed: process 0 cannot open the coordinator on port {port} "
                f"({e.strerror or e}): pick another port in --coordinator HOST:PORT"
            ) from None


def _wait_reachable(host: str, port: int, timeout_s: float) -> None:
    """Another process: wait until the coordinator accepts a connection, at most timeout_s."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            socket.create_connection((host, port), timeout=max(PROBE_S, 1.0)).close()
            return
        except socket.gaierror as e:
            raise ClusterError(
                f"--distributed: cannot resolve the coordinator's host {host!r} ({e.strerror})"
            ) from None
        except OSError as e:
            if time.monotonic() + PROBE_S > deadline:
                raise ClusterError(
                    f"--distributed: cannot reach the coordinator {host}:{port} within "
                    f"{timeout_s:.0f} s ({e.strerror or e}): is process 0 running, and is "
                    "--coordinator its address? (--cluster-timeout S waits longer)"
                ) from None
            time.sleep(PROBE_S)


def _join_watchdog(spec: ClusterSpec, seconds: float) -> threading.Timer:
    """A timer that ends the process, with one line and exit 2, if the join outlasts
    `seconds` (the runtime's own timeout would abort it with a stack trace)."""

    def fire():
        n = spec.num_processes
        msg = (
            f"{MESSAGE_PREFIX}not every process joined the cluster at "
            f"{spec.coordinator} within {spec.timeout_s:.0f} s ({n} expected: start each "
            f"with the same --coordinator and --num-processes {n}, and --process-id "
            f"0..{n - 1}; --cluster-timeout S waits longer)\n"
        )
        os.write(2, msg.encode())
        os._exit(2)

    timer = threading.Timer(seconds, fire)
    timer.daemon = True
    return timer


@contextlib.contextmanager
def _quiet_service_start():
    """Drop the coordination service's start-up warning (recoverable mode is "experimental":
    one log line on every start) by sending stderr to /dev/null while the service object is
    made, and only then: jax.distributed's call of jaxlib's factory is wrapped for the
    duration.  Where that module is laid out otherwise, nothing is wrapped."""
    from jax._src import distributed

    factory_module = getattr(distributed, "_jax", None)
    factory = getattr(factory_module, "get_distributed_runtime_service", None)
    if factory is None:
        yield
        return

    def quiet(*args, **kwargs):
        sys.stderr.flush()
        saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 2)
        try:
            return factory(*args, **kwargs)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(null)

    class _Module:  # the factory wrapped; every other name from jaxlib's module
        def __getattr__(self, name):
            return (
                quiet
                if name == "get_distributed_runtime_service"
                else getattr(factory_module, name)
            )

    distributed._jax = _Module()
    try:
        yield
    finally:
        distributed._jax = factory_module


def initialize(spec: ClusterSpec) -> None:
    """Join the cluster (`jax.distributed.initialize`): before any JAX computation in this
    process.  ClusterError (one line) when process 0's port is taken or the coordinator
    cannot be reached in time; a join that does not complete in time ends the process
    (exit 2, one line on stderr).  On CPU the processes get gloo collectives."""
    import jax
    from jax._src import xla_bridge

    host, port = parse_address(spec.coordinator)
    t0 = time.monotonic()
    if spec.process_id == 0:
        _check_port_free(port)
    else:
        _wait_reachable(host, port, spec.timeout_s)
    if xla_bridge.backends_are_initialized():
        raise RuntimeError(
            "join() must come before any JAX computation in this process (the runtime "
            "cannot join once a backend is up)"
        )
    if "JAX_CPU_COLLECTIVES_IMPLEMENTATION" not in os.environ:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    # a process that dies must not abort the others from inside the runtime (`cluster`)
    jax.config.update("jax_enable_recoverability", True)
    watchdog = _join_watchdog(spec, max(1.0, spec.timeout_s - (time.monotonic() - t0)))
    ids = None if spec.local_device_ids is None else list(spec.local_device_ids)
    watchdog.start()
    try:
        with _quiet_service_start():
            jax.distributed.initialize(
                coordinator_address=spec.coordinator,
                num_processes=spec.num_processes,
                process_id=spec.process_id,
                local_device_ids=ids,
                cluster_detection_method="deactivate",  # `resolve_cluster` did it
                initialization_timeout=int(spec.timeout_s) + RUNTIME_GRACE_S,
                heartbeat_timeout_seconds=max(MIN_RUNTIME_HEARTBEAT_S, int(spec.timeout_s)),
                shutdown_timeout_seconds=max(1, int(spec.timeout_s)),
            )
    finally:
        watchdog.cancel()
