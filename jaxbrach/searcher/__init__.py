"""Batched search: Newton from many guesses at once (`batch`), the guesses (`guesses`), the
deduplication of roots (`dedup`), their classification (`classify_root`) and the whole search
with polish and verification (`run`)."""

from .batch import CODES as CODES
from .batch import CONVERGED as CONVERGED
from .batch import DEDUP_BATCH_TOL as DEDUP_BATCH_TOL
from .batch import NEWTON_FAILED as NEWTON_FAILED
from .batch import NO_RELEASE as NO_RELEASE
from .batch import NO_SECTION as NO_SECTION
from .batch import NONFINITE as NONFINITE
from .batch import OUT_OF_RANGE as OUT_OF_RANGE
from .batch import BatchResult as BatchResult
from .batch import batch_newton as batch_newton
from .batch import masked_newton as masked_newton
from .classify import classify_root as classify_root
from .dedup import Deduplicator as Deduplicator
from .dedup import canonical as canonical
from .dedup import deduplicate as deduplicate
from .guesses import box_sample as box_sample
from .guesses import energy_phase_grid as energy_phase_grid
from .guesses import mid_swing_kinetic_energy as mid_swing_kinetic_energy
from .run import SearchResult as SearchResult
from .run import search as search
from .settings import SearchSettings as SearchSettings
