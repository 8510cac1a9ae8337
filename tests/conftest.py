"""Puts ``tests/_support`` on ``sys.path``, so test modules import the shared helpers there.

pytest runs with ``--import-mode=importlib``, which adds no test folder to ``sys.path``.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "_support"))
