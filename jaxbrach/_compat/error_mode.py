"""equinox's runtime checks in NaN mode in the programs jaxbrach traces, and only there.

Every optimistix, lineax and diffrax solve runs `eqx.error_if` checks.  jaxbrach reports
every failure as a result code; with equinox's default mode ("raise") every check is a host
callback: batched searches run ~3x slower and a compiled program cannot go into JAX's
persistent compilation cache.  So the checks that jaxbrach traces are NaN checks, and the
user's stay in the user's mode (`EQX_ON_ERROR`, default "raise"): `import jaxbrach` changes
nothing in equinox, and a user's `eqx.error_if` raises as without jaxbrach, before or
after jaxbrach has run.

How.  equinox 0.13.8 reads its mode, the module value `equinox._errors.EQX_ON_ERROR` (from
the environment variable, once, at its import), when a check is *traced*, in
`branched_error_if_impl` (behind `eqx.error_if`, `eqx.branched_error_if` and
`Enumeration.error_if`, through `branched_error_if_impl_jit`, an `eqx.filter_jit` of it, or
the function itself).  Setting that module value while jaxbrach traces is not enough:

* it is one value for the whole process, so a user tracing on another thread meanwhile
  would get NaN checks, and a jaxbrach worker thread tracing while the main thread has just
  put the value back would get callbacks;
* JAX caches traces: a jitted function's trace is reused wherever it is called again with
  arguments of the same structure, shapes and dtypes, inside any program.  The check itself
  (`branched_error_if_impl_jit`, one `filter_jit` keyed by the messages) and every
  library's jitted function with a check inside would then keep the mode of whoever traced
  it first: NaN for a user after jaxbrach (tried: a user's `eqx.error_if` with one of
  jaxbrach's messages gave NaN), a callback for jaxbrach after the user.

So `own_error_mode()` does two things while jaxbrach traces, on the tracing thread only:

1. it enters a JAX user context (`jax.make_user_context`, JAX's public way to make its
   tracing, lowering and compilation caches depend on a value of ours; thread-local): a
   trace made inside the block is never reused outside it, nor one made outside reused
   inside.  (JAX's *persistent* compilation cache is keyed by the program itself: the same
   programs are cached as before.)
2. it wraps the two functions above (`scoped.ScopedPatch`: in place while any thread is in a
   block): the wrappers pass `on_error="nan"` where equinox would take its default, on a
   thread inside the block (the user context's value), and pass every other call through
   unchanged, so a user's check traced on another thread meanwhile keeps the user's mode.
   `"nan"` is then also part of the check's own cache key.

The guarantee: every check traced on a thread inside `own_error_mode()` is a NaN check;
every check traced on a thread outside it has exactly equinox's behaviour, whatever the
other threads do and whatever was traced before.  jaxbrach enters the block where it
traces (`infra.jit`: every call and `.lower` of a `jit` function, in and outside the user's
transformations; `infra.stored` and `infra.exported`: the stored programs it traces, on
worker threads too; `clip_floor.diffeqsolve`: every diffrax solve).  A user function that
jaxbrach calls while it traces (the vector field of a custom model) is traced as part of
jaxbrach's program: its checks are NaN checks too.  Programs traced in NaN mode and stored
(`infra.stored`, `infra.exported`) keep their NaN checks when a later process loads them
(nothing is traced there).

The user's explicit choice wins: where the environment variable EQX_ON_ERROR is set (read
once, when this module is imported, as equinox reads it once, when it is imported), the
blocks change nothing and jaxbrach's checks take equinox's mode, as the user's do.

Where equinox's functions are not the ones this was written for (their source no longer
has the lines below), nothing is wrapped, a `RuntimeWarning` says so once, and jaxbrach's
checks take equinox's mode (set EQX_ON_ERROR=nan to keep the speed).

The user context is created once, when this module is imported (JAX asks that this not
happen while other threads call JAX): `infra.stored` imports it before it starts the thread
that loads programs in the background, and every other jaxbrach thread starts later.

Cost: entering and leaving a block, at every call of a `jit` function, took ~10 us on a
busy 2-core machine (~2 us nested in another block of the same thread); a call of a `jit`
function itself takes ~200 us there.
"""

from __future__ import annotations

import functools
import importlib.metadata
import inspect
import os
import warnings

import jax

from .scoped import ScopedPatch, is_marked, marked

MODE = "nan"  # the mode of the checks jaxbrach traces (see above)
ENV = "EQX_ON_ERROR"  # equinox's environment variable: where set, the user's choice stands
_USER_SET = ENV in os.environ  # (read once: see above)
# the mode of this thread's checks, where it is tracing for jaxbrach (None elsewhere); part
# of the key of JAX's tracing, lowering and compilation caches (created once, at import)
_CONTEXT = jax.make_user_context(None)
# the lines of equinox 0.13.8 that the wrappers rely on, as they stand in its source
_CALL_LINES = (
    "branched_error_if_impl_jit(x, pred, index, msgs, on_error=on_error)",
    "branched_error_if_impl(x, pred, index, msgs, on_error=on_error)",
)
_IMPL_LINES = ('if on_error == "default":', "on_error = EQX_ON_ERROR")
_TARGETS = ("branched_error_if_impl_jit", "branched_error_if_impl")


def jaxbrach_mode() -> str | None:
    """The mode of the checks jaxbrach traces: "nan", or None where EQX_ON_ERROR is set
    (then they take equinox's mode, the user's choice)."""
    return None if _USER_SET else MODE


def current_mode() -> str | None:
    """The mode that this thread's block gives checks now, or None outside a block."""
    return _CONTEXT.value


def _resolving(original):
    """`original(x, pred, index, msgs, on_error=...)` with equinox's default replaced by the
    mode of this thread's block (unchanged outside a block)."""

    @marked
    @functools.wraps(original)  # sets __wrapped__ = original
    def impl(x, pred, index, msgs, *, on_error):
        if on_error == "default":
            mode = _CONTEXT.value
            if mode is not None:
                on_error = mode
        return original(x, pred, index, msgs, on_error=on_error)

    return impl


def source_matches(call_source: str, impl_source: str) -> bool:
    """Whether equinox's `branched_error_if` and `branched_error_if_impl` have the lines
    the wrappers rely on."""
    return all(line in call_source for line in _CALL_LINES) and all(
        line in impl_source for line in _IMPL_LINES
    )


def _find_patches():
    """The two functions and their wrappers, or None (warned) where equinox is not the one
    this module was written for."""
    try:
        import equinox._errors as errors
    except ImportError as e:
        return _unrecognised(f"equinox._errors cannot be imported ({e})")
    found = [getattr(errors, name, None) for name in ("branched_error_if", *_TARGETS)]
    if any(f is None or is_marked(f) for f in found):
        return _unrecognised("equinox._errors has no branched_error_if_impl(_jit)")
    try:
        sources = inspect.getsource(found[0]), inspect.getsource(errors.branched_error_if_impl)
    except (OSError, TypeError):  # no source files (a frozen install)
        return _unrecognised("the source of equinox._errors cannot be read")
    if not source_matches(*sources):
        return _unrecognised("equinox._errors.branched_error_if is not equinox 0.13.8's")
    return [(errors, name, f, _resolving(f)) for name, f in zip(_TARGETS, found[1:])]


def _unrecognised(reason: str) -> None:
    try:
        version = importlib.metadata.version("equinox")
    except importlib.metadata.PackageNotFoundError:
        version = "?"
    warnings.warn(
        f"jaxbrach: {reason} (equinox {version}; written for 0.13.8), so jaxbrach's "
        f"programs take equinox's error mode ({ENV}, default raise): their checks are host "
        f"callbacks, slower and not cached; set {ENV}=nan for jaxbrach's speed",
        RuntimeWarning,
        stacklevel=5,
    )
    return None


_PATCH = ScopedPatch(_find_patches)


class _Block:
    """A block of `own_error_mode()` (a class, not a generator: it is entered at every call
    of a `jit` function)."""

    __slots__ = ("_context",)

    def __enter__(self) -> None:
        self._context = None
        if _USER_SET or _CONTEXT.value == MODE:  # the user's mode, or nested in a block
            return
        _PATCH.acquire()
        self._context = _CONTEXT(MODE)
        self._context.__enter__()

    def __exit__(self, *exc) -> None:
        if self._context is not None:
            self._context.__exit__(*exc)
            _PATCH.release()


def own_error_mode() -> _Block:
    """`with own_error_mode():` the checks this thread traces within the block are NaN
    checks (see the module docstring); nothing changes where EQX_ON_ERROR is set, nor for
    other threads."""
    return _Block()
