"""The `jaxbrach` command line: one module per command (JSON keys: docs/json.md)."""

from .main import build_parser as build_parser
from .main import entry as entry
from .main import main as main
