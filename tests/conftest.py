"""Session-wide test settings: the probe cache (``SLOPELAND_CACHE_DIR``) in a folder of this session only, so
no test reads a pass another session left behind, and every child process the tests start shares it."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

_CACHE = tempfile.mkdtemp(prefix="slopeland-test-cache-")
atexit.register(shutil.rmtree, _CACHE, True)
os.environ["SLOPELAND_CACHE_DIR"] = _CACHE
