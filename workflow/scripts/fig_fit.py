"""Rule fig_fit: rmse heat map over (beta, sigma_r) with the fitted optima, one column per body model."""
import sys

sys.stderr = open(snakemake.log[0], "w")  # noqa: SIM115 - the rule's log
import pandas as pd

from dipbalance.fitplots import heat_map
from dipbalance.io import read_json, read_table


def _files(x):
    return [x] if isinstance(x, str) else list(x)


grid = pd.concat([read_table(f) for f in _files(snakemake.input.grid)], ignore_index=True)
optima = [read_json(f) for f in _files(snakemake.input.optimum)]
comparison = getattr(snakemake.params, "comparison", None)
heat_map(grid, optima, out_paths=list(snakemake.output), comparison=comparison)
