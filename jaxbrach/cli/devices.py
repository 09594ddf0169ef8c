"""`jaxbrach devices`: what JAX sees here, how a search would run on it, the caches in use."""

from __future__ import annotations

import os

from .common import EXIT_OK, emit
from .environment import LIBRARIES, versions


def describe() -> dict:
    """The devices document (`jaxbrach devices --json`; docs/json.md, "devices")."""
    import jax

    from ..infra.exported import exported_dir
    from ..infra.pool import cpu_cores
    from ..searcher.settings import SearchSettings

    devices = jax.devices()
    settings = SearchSettings()
    platform = devices[0].platform
    kinds = sorted({d.device_kind for d in devices})
    exported = exported_dir()
    return {
        "backend": jax.default_backend(),
        "devices": len(devices),
        "device_kinds": kinds,
        "cores": cpu_cores(),
        "search": {
            "strategy": settings.resolved_strategy(platform),
            "workers": settings.resolved_workers(devices),
            "chunk": settings.chunk,
            "guesses_per_call": settings.chunk * len(devices),
            "sharded": len(devices) > 1,
        },
        "cache_dir": jax.config.jax_compilation_cache_dir or None,
        "exported_dir": str(exported) if exported else None,
        "xla_flags": os.environ.get("XLA_FLAGS") or None,
        "versions": versions(),
    }


def _text(doc: dict) -> str:
    s = doc["search"]
    v = doc["versions"]
    lines = [
        f"backend      {doc['backend']}: {doc['devices']} device(s), "
        + ", ".join(doc["device_kinds"]),
        f"host cores   {doc['cores']}",
        f"search       strategy {s['strategy']}, {s['workers']} worker(s), chunk {s['chunk']} "
        f"per device ({s['guesses_per_call']} guesses per call"
        + (", sharded over the devices)" if s["sharded"] else ")"),
        f"cache        {doc['cache_dir'] or 'off'}",
        f"programs     {doc['exported_dir'] or 'off (the compilation cache is off)'}",
        "versions     " + ", ".join(f"{k} {v[k] or '?'}" for k in LIBRARIES),
    ]
    if doc["xla_flags"]:
        lines.append(f"XLA_FLAGS    {doc['xla_flags']}")
    if doc["backend"] == "cpu" and doc["devices"] == 1 and doc["cores"] > 1:
        lines.append(
            "             (one CPU device: a search runs one call per core; "
            "XLA_FLAGS=--xla_force_host_platform_device_count=N gives N devices)"
        )
    return "\n".join(lines)


def cmd_devices(args) -> int:
    doc = describe()
    emit(doc, args.json, _text(doc))
    return EXIT_OK


def add_parser(sub) -> None:
    """Register `jaxbrach devices`."""

    sp = sub.add_parser(
        "devices",
        help="the JAX backend and devices, how a search would run, the caches in use",
        description="Show the JAX backend and its devices (kind, count), the host's cores, how "
        "`search` would run here (strategy, workers, guesses per call), the compilation "
        "cache and stored-program folders, and the library versions.",
    )
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_devices)
