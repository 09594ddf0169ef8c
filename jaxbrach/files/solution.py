"""Solution files: JSON holding everything needed to rebuild a gait."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..gait.shooting import Gait
from ..model.builders import MODELS
from ..model.chain import Chain
from ..model.segments import Link

FORMAT = "jaxbrach-solution/1"


def chain_to_dict(chain: Chain) -> dict:
    """The chain's defining links (one arm from the shoulder out, torso, shoulder mass)."""
    k = chain.n_arm
    arm = []
    for a in range(k):
        i = k - 1 - a  # support link i is arm link a
        arm.append(
            {
                "name": chain.link_names[i].removeprefix("support "),
                "length": float(chain.lengths[i]),
                "mass": float(chain.masses[i]),
                "com": float(chain.coms[i]),
                "inertia": float(chain.inertias[i]),
            }
        )
    torso = None
    t = chain.torso_index()
    if t is not None:
        torso = {
            "name": chain.link_names[t],
            "length": float(chain.lengths[t]),
            "mass": float(chain.masses[t]),
            "com": float(chain.coms[t]),
            "inertia": float(chain.inertias[t]),
        }
    return {
        "name": chain.name,
        "arm": arm,
        "torso": torso,
        "shoulder_mass": float(chain.shoulder_mass),
        "joint_names": list(chain.joint_names),
        "g": float(chain.g),
    }


def chain_from_dict(d: dict) -> Chain:
    return Chain.build(
        d["name"],
        [Link(**a) for a in d["arm"]],
        torso=Link(**d["torso"]) if d.get("torso") else None,
        shoulder_mass=d.get("shoulder_mass", 0.0),
        joint_names=d.get("joint_names"),
        g=d.get("g", 9.81),
    )


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, np.generic):
        return _clean(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def save_solution(path, chain: Chain, gait: Gait, report: dict) -> str:
    """Write a solution file: model parameters, gait, release, crossing, rates and the report."""
    doc = {
        "format": FORMAT,
        "model": chain.name,
        "model_params": chain_to_dict(chain),
        "gait": gait.kind,
        "crossing": gait.crossing,
        **{k: v for k, v in report.items() if k not in ("model", "gait", "crossing")},
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(doc), indent=2) + "\n")
    return str(path)


def load_solution(path) -> tuple[Chain, Gait, dict]:
    """Read a solution file: (chain, gait, document).

    Raises:
        ValueError: if the file is not a jaxbrach solution file.
    """
    try:
        doc = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"no such solution file: {path}") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path} is not JSON ({e})") from None
    if not isinstance(doc, dict) or "rates" not in doc or "gait" not in doc:
        raise ValueError(f"{path} is not a jaxbrach solution file (no rates/gait)")
    if "model_params" in doc:
        chain = chain_from_dict(doc["model_params"])
    elif doc.get("model") in MODELS:
        chain = MODELS[doc["model"]]()
    else:
        raise ValueError(f"{path}: unknown model {doc.get('model')!r} and no model_params")
    gait = Gait(doc["gait"], crossing=int(doc.get("crossing") or 1))
    return chain, gait, doc
