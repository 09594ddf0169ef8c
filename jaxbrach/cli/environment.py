"""What a result was computed with: the versions of jaxbrach and the libraries its results
depend on, and the device (the `environment` key of the JSON outputs; `jaxbrach devices`)."""

from __future__ import annotations

import importlib.metadata

LIBRARIES = ("jaxbrach", "jax", "jaxlib", "diffrax", "optimistix", "equinox", "lineax")


def versions() -> dict[str, str | None]:
    """Installed versions of jaxbrach and the libraries its results depend on."""
    out: dict[str, str | None] = {}
    for name in LIBRARIES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:  # e.g. run from a source tree
            out[name] = None
    return out


def environment() -> dict:
    """What a result was computed with: library versions and the device (for JSON outputs)."""
    import jax

    devices = jax.devices()
    return {
        "versions": versions(),
        "backend": jax.default_backend(),
        "devices": len(devices),
        "device_kinds": sorted({d.device_kind for d in devices}),
    }
