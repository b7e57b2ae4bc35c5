import sys
from pathlib import Path

_here = Path(__file__).resolve().parent
if str(_here) not in sys.path:
    sys.path.insert(0, str(_here))
# python/ goes last so that an installed erg (with its built _core) takes precedence
if str(_here.parent / "python") not in sys.path:
    sys.path.append(str(_here.parent / "python"))

# Hypothesis: a fixed, derandomized profile on CI (CI=true), so a run is reproducible.
try:
    from hypothesis import settings as _hypothesis_settings
except ImportError:  # pragma: no cover - hypothesis is in the test extras
    pass
else:
    _hypothesis_settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
    import os as _os

    if _os.environ.get("CI", "").lower() in ("true", "1"):
        _hypothesis_settings.load_profile("ci")


import zlib as _zlib

import numpy as _np
import pytest as _pytest


@_pytest.fixture
def rng(request):
    """A random generator seeded from the test's own id: reproducible, and not shared
    between tests (one test's draws never shift another's)."""
    return _np.random.default_rng(_zlib.crc32(request.node.nodeid.encode()))
