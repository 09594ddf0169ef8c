"""jaxbrach: collisionless periodic brachiation gaits by differentiable shooting in JAX."""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from ._builders import MODELS as MODELS  # noqa: E402
from ._builders import arm_link as arm_link
from ._builders import custom_chain as custom_chain
from ._builders import five_link as five_link
from ._builders import forearm_link as forearm_link
from ._builders import get_model as get_model
from ._builders import point_mass_model as point_mass_model
from ._builders import rigid_body as rigid_body
from ._builders import three_link as three_link
from ._builders import torso_link as torso_link
from ._builders import two_link as two_link
from ._builders import upper_arm_link as upper_arm_link
from ._model import Chain as Chain  # noqa: E402
from ._segments import Link as Link  # noqa: E402
from ._segments import cylinder as cylinder
from ._segments import glue as glue
from ._segments import massless as massless
from ._segments import point_mass as point_mass
from ._segments import segment as segment

__version__ = "0.1.0"
