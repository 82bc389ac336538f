"""Rule fit_grid: band-weighted closed-form fit of (beta, sigma_r) to the human curve for one body model."""
import sys

sys.stderr = open(snakemake.log[0], "w")  # noqa: SIM115 - the rule's log
from dipbalance.fit import run_fit_grid

p = snakemake.params
out = run_fit_grid(p.body_spec, p.body_name, p.fit, p.analysis, p.comparison, p.fs, snakemake.input.human,
                   snakemake.output.grid, snakemake.output.optimum, Q=getattr(p, "Q", None))
for key in ("paper_procedure", "rmse", "paper_best_fit"):
    o = out[key]
    print(f"{p.body_name} {key}: beta={o['beta']:g} sigma_r={o['sigma_r']:g} rmse={o['rmse']:.4f} "
          f"diff_low={o['diff_low_mean']:+.3f} diff_high={o['diff_high_mean']:+.3f}", file=sys.stderr)
print(f"{p.body_name}: {out['seconds']:.1f} s", file=sys.stderr)
