"""Rule fig_tornado: sensitivity of crossing frequency and asymptote to the body parameters (tornado chart)."""
import sys

sys.stderr = open(snakemake.log[0], "w")  # noqa: SIM115 - the rule's log
import pandas as pd

from dipbalance.fitplots import tornado
from dipbalance.io import read_table

files = snakemake.input.sensitivity if hasattr(snakemake.input, "sensitivity") else snakemake.input
files = [files] if isinstance(files, str) else list(files)
tornado(pd.concat([read_table(f) for f in files], ignore_index=True), out_paths=list(snakemake.output))
