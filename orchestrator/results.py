"""Former location of the results reader, kept so that user scripts written against it still run.

Use :mod:`orchestrator.cosim.results` (``from orchestrator.cosim.results import load_results``).
"""
import warnings

from orchestrator.cosim.results import load_results, read_info

__all__ = ["load_results", "read_info"]

warnings.warn("orchestrator.results moved to orchestrator.cosim.results", DeprecationWarning, stacklevel=2)
