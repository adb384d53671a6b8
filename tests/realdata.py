"""Where the real lab logs are: ``shared/realdata`` beside the repository (as CI lays it
out), else this workplace's ``/work/shared/realdata``."""

from pathlib import Path

_CANDIDATES = (
    Path(__file__).resolve().parents[2] / "shared" / "realdata",
    Path("/work/shared/realdata"),
)
REALDATA = next((p for p in _CANDIDATES if p.is_dir()), _CANDIDATES[0])
