"""`--distributed`: `jaxbrach search`, `continue FILE...` and `simulate --grid` over several
processes or hosts (docs/guides/big-search.md, "Several processes or hosts"; the engine:
`distributed.cluster`, `searcher.distributed` for the search, `distributed.gather` for the
others; the commands' own parts: `cli.cluster_jobs`)."""

from __future__ import annotations

from .common import EXIT_FAILED, EXIT_OK, BadInput, _emit, _progress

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


class ProgressLine:
    """Whether a progress line (\\r) is left open on stderr, and `end` that ends it (so that
    a message after a failure starts a line of its own)."""

    def __init__(self):
        self.open = False

    def wrap(self, show, is_open=None):
        """`show(*a)`, the line marked open after it while `is_open(*a)` (default: while
        a[0] < a[1], done < total)."""

        def bar(*a):
            show(*a)
            self.open = a[0] < a[1] if is_open is None else is_open(*a)

        return bar

    def end(self) -> None:
        import sys

        if self.open:
            sys.stderr.write("\n")
            self.open = False


def run_on_cluster(args, job: str, work) -> int:
    """Join the cluster and run `work(cluster, line)` in its session (`line`: the
    ProgressLine of this process), SIGTERM as Ctrl-C; `work` returns what to do once the
    cluster is left (a call returning the exit status: process 0 prints its output
    there).  A cluster that cannot be joined, or processes given different jobs, are bad
    input (exit 2, one line); a process lost or failed mid-run is one line, exit 1."""
    from ..distributed.cluster import MESSAGE_PREFIX, ClusterError, PeerLost
    from ..searcher.progress import terminate_as_interrupt

    cluster = join_cluster(args)
    cluster.job = job
    line = ProgressLine()
    try:
        with cluster.session(), terminate_as_interrupt():
            after = work(cluster, line)
    except ClusterError as e:
        line.end()
        raise BadInput(str(e)) from None
    except PeerLost as e:
        line.end()
        _progress(f"{MESSAGE_PREFIX}{e}")
        return EXIT_FAILED
    except BaseException:  # an interrupt, say: its message on a line of its own
        line.end()
        raise
    return after()


def other_process_line(cluster, what: str, elapsed_s: float) -> int:
    """Print the one stderr line of a process other than 0 (`what`: "continued 2 of 5
    families"); EXIT_OK."""
    _progress(
        f"jaxbrach: process {cluster.process_id} of {cluster.num_processes}: {what} in "
        f"{elapsed_s:.1f} s; results sent to process 0"
    )
    return EXIT_OK


def cmd_search_distributed(args) -> int:
    """`jaxbrach search ... --distributed`: process 0 prints and writes what a one-process
    search would (plus `processes`); the others print one line on stderr."""

    def work(cluster, line):
        from ..searcher.distributed import distributed_search, share
        from ..searcher.run import _progress_bar
        from .search import _result_doc, _setup, _write_search_files

        model, gait, guesses, energy, phase, settings = _setup(args)
        bar = None
        if cluster.is_main and not args.no_progress:
            n = len(share(len(guesses), cluster.process_id, cluster.num_processes))
            bar = line.wrap(_progress_bar(n))
        res = distributed_search(
            cluster, model, gait, guesses, release_deg=args.release, settings=settings,
            progress=bar,
        )  # fmt: skip
        if not cluster.is_main:
            return lambda: _progress(res.line()) or EXIT_OK
        out = _result_doc(args, model, gait, res, processes=cluster.num_processes)
        if args.out:
            _write_search_files(args, model, gait, res, out, guesses, energy, phase)
        return lambda: _search_output(args, model, gait, res, out)

    return run_on_cluster(args, "search", work)


def _search_output(args, model, gait, res, out) -> int:
    from .search import _search_text

    _emit(out, args.json, _search_text(model, gait, res, out, args.out))
    return EXIT_OK if res.solutions else EXIT_FAILED
