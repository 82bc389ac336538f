"""Rule reproduction: the claim-by-claim reproduction report."""
from dipbalance.io import rule_log
from dipbalance.reproduction import report_from_workflow

with rule_log(snakemake.log[0]):
    report_from_workflow(snakemake.input, snakemake.params, snakemake.output[0])
