"""The whole chain of ``epid demo`` / ``epid run``: logs -> project -> gains -> C -> report.

- :mod:`epid.chain.manifest`: ``epid-run.toml``, which log is which experiment;
- :mod:`epid.chain.run`: :func:`run_chain`, the stages in order;
- :mod:`epid.chain.result`: what a run gives (:class:`ChainResult`, :class:`Stage`,
  :class:`StageKind`, :class:`ClosedLoop` and the exports by their :class:`Case`,
  :class:`ControllerVerdict`);
- :mod:`epid.chain.summary`: what report.html says (the comparisons, the summary);
- :mod:`epid.chain.report`: the HTML page.
"""

from epid.chain.result import Case, ChainResult, ClosedLoop, ControllerVerdict, Stage, StageKind
from epid.chain.run import law_case, run_chain

__all__ = [
    "Case", "ChainResult", "ClosedLoop", "ControllerVerdict", "Stage", "StageKind",
    "law_case", "run_chain",
]  # fmt: skip
