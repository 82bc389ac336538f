"""Rule poststroke_report: the report section on the post-stroke study (results/report/poststroke.md)."""

from dipbalance.io import rule_log
from dipbalance.pipeline.poststroke import write_poststroke_report

p, i = snakemake.params, snakemake.input
with rule_log(snakemake.log[0]):
    write_poststroke_report(
        i.fits, i.subjects, i.comparisons, p.sources, p.recordings["comparison"], snakemake.output[0]
    )
