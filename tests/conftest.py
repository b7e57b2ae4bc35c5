import sys
from pathlib import Path

_here = Path(__file__).resolve().parent
if str(_here) not in sys.path:
    sys.path.insert(0, str(_here))
# python/ goes last so that an installed erg (with its built _core) takes precedence
if str(_here.parent / "python") not in sys.path:
    sys.path.append(str(_here.parent / "python"))
