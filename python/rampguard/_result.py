"""The result of ``rampguard.run``."""

from __future__ import annotations

from typing import Any, Dict


class RunResult:
    """What a run produced, as the command line writes it.

    - ``summary``: summary.json, as a dict (the same numbers).
    - ``timeseries``: the timeseries.csv columns (``t``, ``alpha``, ``sigma``, ..., ``r``,
      ``r_stat``, ``zeta_1``.., ``best_detector``, ``alarm``, then one column per sensor) as
      numpy arrays, in the file's column order.
    - ``fields``: ``t`` (n_t), ``x`` (n_x) and ``rho``, ``q``, ``v`` as n_t x n_x arrays.
    - ``scenario``: the resolved scenario (seed in place).
    """

    def __init__(self, summary: Dict[str, Any], timeseries: Dict[str, Any],
                 fields: Dict[str, Any], scenario: Any):
        self.summary = summary
        self.timeseries = timeseries
        self.fields = fields
        self.scenario = scenario

    def to_pandas(self):
        """The time series as a pandas DataFrame (one column per timeseries.csv column).
        Needs pandas (``pip install pandas``); rampguard itself does not."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("RunResult.to_pandas() needs pandas: pip install pandas") from e
        return pd.DataFrame(self.timeseries)

    def __repr__(self) -> str:
        n = len(self.timeseries.get("t", []))
        return f"RunResult(scenario={self.summary.get('scenario')!r}, samples={n})"
