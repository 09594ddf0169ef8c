"""`--distributed`: `jaxbrach search`, `continue FILE...` and `simulate --grid` over several
processes or hosts (docs/guides/big-search.md, "Several processes or hosts"): the flags, their
checks and the run of one command's work on a cluster, whatever the command (the engine:
`distributed.cluster`; the commands' own parts: `cli.cluster_jobs`)."""

from __future__ import annotations

from .common import EXIT_FAILED, EXIT_OK, BadInput, status_line
from .progress import ProgressLine

CLUSTER_FLAGS = ("coordinator", "num_processes", "process_id", "cluster_timeout")


def add_cluster_args(sp) -> None:
    """--distributed and the cluster it joins."""
    from .names import CLUSTER_TIMEOUT_S as DEFAULT_TIMEOUT_S  # (the searcher is heavy)

    g = sp.add_argument_group(
        "several processes or hosts",
        "join a jax.distributed cluster (search, continue with several files, simulate "
        "--grid): every process runs the same command, computes its share (of the guesses, "
        "the files, the grid points) on its own devices, and process 0 gathers the results, "
        "prints the output and writes the files; the others print one line on stderr",
    )
    g.add_argument(
        "--distributed",
        action="store_true",
        help="join the cluster given below, or the one JAX detects (SLURM, Open MPI, ...)",
    )
    g.add_argument("--coordinator", metavar="HOST:PORT", help="process 0's address and a port")
    g.add_argument("--num-processes", type=int, metavar="N", help="processes in the cluster")
    g.add_argument("--process-id", type=int, metavar="I", help="this process: 0 .. N-1")
    g.add_argument(
        "--cluster-timeout",
        type=float,
        metavar="S",
        help=f"seconds to wait for every process to join, and of silence after which a "
        f"process counts as lost (default {DEFAULT_TIMEOUT_S:.0f})",
    )


def check_cluster_args(args) -> None:
    """The cluster flags need --distributed; a distributed search cannot be resumed."""
    given = [f for f in CLUSTER_FLAGS if getattr(args, f, None) is not None]
    if given and not args.distributed:
        flag = "--" + given[0].replace("_", "-")
        raise BadInput(f"{flag} needs --distributed")
    if args.distributed and getattr(args, "resume", False):
        raise BadInput(
            "--resume is for one-process searches: a distributed search keeps no progress "
            "record (rerun it whole)"
        )


def join_cluster(args):
    """Join the cluster `args` name (or JAX detects): a ClusterError is bad input."""
    from ..distributed.cluster import DEFAULT_TIMEOUT_S, ClusterError, join, resolve_cluster

    timeout = DEFAULT_TIMEOUT_S if args.cluster_timeout is None else args.cluster_timeout
    try:
        spec = resolve_cluster(args.coordinator, args.num_processes, args.process_id, timeout)
        return join(spec)
    except ClusterError as e:
        raise BadInput(str(e)) from None


def run_on_cluster(args, job: str, work) -> int:
    """Join the cluster and run `work(cluster, line)` in its session (`line`: the
    ProgressLine of this process), SIGTERM as Ctrl-C; `work` returns what to do once the
    cluster is left (a call returning the exit status: process 0 prints its output
    there).  A cluster that cannot be joined, or processes given different jobs, are bad
    input (exit 2, one line); a process lost or failed mid-run is one line, exit 1."""
    from ..distributed.cluster import MESSAGE_PREFIX, ClusterError, PeerLost
    from ..infra.interrupt import interrupts_raised

    cluster = join_cluster(args)
    cluster.job = job
    line = ProgressLine()
    try:
        with cluster.session(), interrupts_raised():
            after = work(cluster, line)
    except ClusterError as e:
        line.end()
        raise BadInput(str(e)) from None
    except PeerLost as e:
        line.end()
        status_line(f"{MESSAGE_PREFIX}{e}")
        return EXIT_FAILED
    except BaseException:  # an interrupt, say: its message on a line of its own
        line.end()
        raise
    return after()


def other_process_line(cluster, what: str, elapsed_s: float) -> int:
    """Print the one stderr line of a process other than 0 (`what`: "continued 2 of 5
    families"); EXIT_OK."""
    status_line(
        f"jaxbrach: process {cluster.process_id} of {cluster.num_processes}: {what} in "
        f"{elapsed_s:.1f} s; results sent to process 0"
    )
    return EXIT_OK
