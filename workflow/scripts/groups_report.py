"""Rule groups_report: the report section "Younger and older adults" and the estimator-bias paragraph."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.groups import write_groups_report

i = snakemake.input
with job_log(snakemake):
    write_groups_report(i.fits, i.optimum[0], snakemake.output[0], i.get("subjects"), i.get("tests"), i.bias)
