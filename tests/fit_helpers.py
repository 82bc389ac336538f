"""Synthetic tables of the fit stages, shared by the tests of their figures (test_figures.py, test_fit.py)."""

from __future__ import annotations

import pandas as pd


def sensitivity_table(bodies=("table1",), refit=None, parameters=("m1", "l1", "j2")) -> pd.DataFrame:
    """Rows of the sensitivity table (the columns of ``results/fit/{body}/sensitivity.parquet``) for
    ``bodies`` x ``parameters`` x sign: ``j2`` has no effect, the others move the crossing and the asymptote
    with the sign; with ``refit`` (``"refit"``, ``"refined"``), that optimum's columns and its base values."""
    rows = []
    for body in bodies:
        for p in parameters:
            for sg in (1, -1):
                r = {
                    "body_model": body,
                    "alpha": 1e6,
                    "beta": 0.3,
                    "sigma_r": 0.9,
                    "rel": 0.02,
                    "parameter": p,
                    "sign": sg,
                    "d_crossing": 0.0 if p == "j2" else 0.01 * sg,
                    "d_asymptote": 0.0 if p == "j2" else -0.002 * sg,
                    "base_crossing_interp_hz": 1.3,
                    "base_asymptote": 0.48,
                }
                if refit:
                    r.update(
                        {
                            f"{refit}_paper_beta": 0.22 + 0.01 * sg,
                            f"{refit}_paper_sigma_r": 1.0,
                            f"{refit}_rmse_beta": 0.25,
                            f"{refit}_rmse_sigma_r": 0.8 + 0.01 * sg,
                            f"base_{refit}_paper_beta": 0.22,
                            f"base_{refit}_paper_sigma_r": 1.0,
                            f"base_{refit}_rmse_beta": 0.25,
                            f"base_{refit}_rmse_sigma_r": 0.8,
                        }
                    )
                rows.append(r)
    return pd.DataFrame(rows)
