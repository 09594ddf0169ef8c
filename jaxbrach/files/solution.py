"""Solution files: JSON holding everything needed to rebuild a gait."""

from __future__ import annotations

import math

import numpy as np

from ..gait.gaits import Gait
from ..model.builders import MODELS
from ..model.chain import Chain
from ..model.parameters import Structure
from ..model.segments import Link
from .atomic import write_json_atomic
from .reading import read_json_file

FORMAT = "jaxbrach-solution/2"  # /2: named parameters and the structure; /1 files load too


def chain_to_dict(chain: Chain) -> dict:
    """Everything that rebuilds the chain: its name, structure and named parameters."""
    return {
        "name": chain.name,
        "structure": chain.structure.to_dict(),
        "joint_names": list(chain.joint_names),
        "parameters": chain.parameters(),
    }


def chain_from_dict(d: dict) -> Chain:
    """The chain of `chain_to_dict`, or of a format-1 file's list of links.

    A format-1 file of an embedded model is read as that model (its named parameters), with
    the file's links checked against the model's to 1e-12; other format-1 chains are built
    from their links.

    Raises:
        ValueError: if the parameters are unknown or invalid for the structure.
    """
    if "structure" in d:
        structure = Structure.from_dict(d["structure"])
        return Chain.from_structure(d["name"], structure, d["parameters"], d["joint_names"])
    links = Chain.build(
        d["name"],
        [Link(**a) for a in d["arm"]],
        torso=Link(**d["torso"]) if d.get("torso") else None,
        shoulder_mass=d.get("shoulder_mass", 0.0),
        joint_names=d.get("joint_names"),
        g=d.get("g", 9.81),
    )
    if d["name"] not in MODELS:
        return links
    model = MODELS[d["name"]]().replace({"g": d.get("g", 9.81)})
    derived = ("lengths", "masses", "coms", "inertias")
    if model.n == links.n and all(
        np.allclose(getattr(model, k), getattr(links, k), rtol=1e-12, atol=1e-15) for k in derived
    ):
        return model
    return links  # an embedded model's name with other links: keep the file's links


def json_ready(x):
    if isinstance(x, dict):
        return {k: json_ready(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_ready(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_ready(x.tolist())
    if isinstance(x, np.generic):
        return json_ready(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def save_solution(path, chain: Chain, gait: Gait, report: dict) -> str:
    """Write a solution file: model parameters, gait, release, crossing, rates and the report.

    Arguments:
        path: the file to write (atomically: a reader never sees half a file).
        chain: the model.
        gait: the gait.
        report: the solve-style object of the gait (`solution_report`: rates, release_deg,
            residual, energy, ...); its keys go into the file.

    Returns:
        The path written.
    """
    return write_json_atomic(path, solution_document(chain, gait, report))


def solution_document(chain: Chain, gait: Gait, report: dict) -> dict:
    """The JSON document `save_solution` writes (non-finite numbers as null)."""
    doc = {
        "format": FORMAT,
        "model": chain.name,
        "parameters": chain.parameters(),
        "model_params": chain_to_dict(chain),
        "gait": gait.kind,
        "crossing": gait.crossing,
        **{k: v for k, v in report.items() if k not in ("model", "gait", "crossing")},
    }
    return json_ready(doc)


def load_solution(path) -> tuple[Chain, Gait, dict]:
    """Read a solution file: (chain, gait, document).

    Arguments:
        path: a file written by `save_solution` (`jaxbrach solve --save`, `search --out`,
            ...); format 1 and 2 files load.

    Returns:
        (chain, gait, doc): the model with the file's parameters, the `Gait` and the whole
        JSON document (`doc["rates"]`, `doc["release_deg"]`, ...).

    Raises:
        ValueError: if the file is not a jaxbrach solution file.
    """
    doc = read_json_file(path)
    if not isinstance(doc, dict) or "rates" not in doc or "gait" not in doc:
        raise ValueError(f"{path} is not a jaxbrach solution file (no rates/gait)")
    try:
        if "model_params" in doc:
            chain = chain_from_dict(doc["model_params"])
        elif doc.get("model") in MODELS:
            chain = MODELS[doc["model"]]()
        else:
            raise ValueError(f"unknown model {doc.get('model')!r} and no model_params")
        if isinstance(doc.get("parameters"), dict):  # the readable copy wins when edited
            chain = chain.replace(doc["parameters"])
        gait = Gait(doc["gait"], crossing=_crossing(doc.get("crossing"), path))
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: not a valid jaxbrach solution file ({e})") from None
    check_fields(doc, chain, gait, path)
    return chain, gait, doc


READS = ("jaxbrach-solution/1", FORMAT)


def _crossing(value, path) -> int:
    """The file's `crossing`: a whole number >= 1; missing or null (older files) is 1."""
    if value is None:
        return 1
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"field 'crossing' must be a whole number >= 1, got {value!r}")
    return value


def _finite(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def check_fields(doc: dict, chain: Chain, gait: Gait, path) -> None:
    """The schema of a loaded solution document, field by field.

    Raises:
        ValueError: naming the bad field and what it must be."""
    fmt = doc.get("format", READS[0])  # the first files had no format field
    if fmt not in READS:
        newer = isinstance(fmt, str) and fmt.startswith("jaxbrach-solution/")
        raise ValueError(
            f"{path}: field 'format' is {fmt!r}; this jaxbrach reads {', '.join(READS)}"
            + (" (the file is from a newer jaxbrach: upgrade)" if newer else "")
        )
    rates = doc["rates"]
    if not (isinstance(rates, list) and len(rates) == chain.n and all(map(_finite, rates))):
        raise ValueError(
            f"{path}: field 'rates' must be {chain.n} finite numbers for {chain.name}, "
            f"got {rates!r}"
        )
    rel = doc.get("release_deg")
    if gait.ricochet and not (_finite(rel) and 0 < rel < 180):
        raise ValueError(
            f"{path}: field 'release_deg' must be a number in (0, 180) for a ricochet gait, "
            f"got {rel!r}"
        )
    if not gait.ricochet and rel is not None:
        raise ValueError(
            f"{path}: field 'release_deg' is {rel!r} in a {gait.kind} gait: a release angle "
            "belongs to a ricochet gait (null here, or gait 'ricochet')"
        )
    named = doc.get("model")
    if "model_params" in doc and named is not None and named != chain.name:
        raise ValueError(
            f"{path}: field 'model' is {named!r}, but its model_params describe the "
            f"{chain.name} model: the file contradicts itself"
        )
