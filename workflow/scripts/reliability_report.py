"""Rule reliability_report: the report section on the test-retest reliability of the IP
(results/report/reliability.md)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.reliability import write_reliability_report

i, p = snakemake.input, snakemake.params
with job_log(snakemake):
    rel = p.recordings["reliability"]
    write_reliability_report(i.bands, i.curve, i.measures, rel, p.source["source"], snakemake.output[0])
