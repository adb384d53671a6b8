"""The adaptive law's floor on a small rig sample (issue 10, "Done when").

The CI seeds 5000-5009 of :mod:`epid.rigs.family` (no law constant was chosen on them: the
adaptive law's were chosen on design seeds 0-49 and checked on 50-99), each identified by
epid's own chain from its own simulated logs, then the exported C controller against the
C plant of the rig's truth, both loads: 10 rigs x 10 moves per load. The floor is the
issue's: at least 90 % of the moves within 1 mm (overshoot and settled error), so the law
cannot quietly regress. On the code of this commit the sample gives 92 % unloaded and
94 % loaded (the improved law 65 % / 65 %, the paper's 0 % / 5 %); about 25 s of CPU.
"""

from __future__ import annotations

import pytest
from toolchains import need

from epid.rigs.evaluate import evaluate
from epid.rigs.family import CI_SEEDS

FLOOR = 0.90


@pytest.mark.long  # ten rigs through the chain and the C closed loop (about 25 s)
def test_the_adaptive_law_holds_1_mm_on_the_ci_rigs(tmp_path):
    need("make", "gcc")
    res = evaluate(CI_SEEDS, laws=("adaptive",), loads=(False, True), cache=tmp_path, jobs=2)
    assert all(o.identified.ok for o in res.outcomes), [o.identified.error for o in res.outcomes]
    for loaded in (False, True):
        s = res.summary("adaptive", loaded)
        assert (s.rigs, s.moves) == (len(CI_SEEDS), 10 * len(CI_SEEDS)), s.row()
        assert s.failures == (), s.failures
        assert s.within_1mm >= FLOOR, s.row()
