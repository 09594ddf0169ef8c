"""The result vocabulary (defined in `hybrid/results.py`, the lowest room that reports
failures: events not reached), re-exported where solves are."""

from ..hybrid.results import RESULT_NAMES as RESULT_NAMES
from ..hybrid.results import RESULTS as RESULTS
from ..hybrid.results import code as code
from ..hybrid.results import result_name as result_name
