"""Rule reproduction: the claim-by-claim reproduction report and claims.csv."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.report import reproduction_report

i, p = snakemake.input, snakemake.params
with job_log(snakemake):
    reproduction_report(
        comparison=i.comparison,
        summary=i.summary,
        curves=i.curves,
        appendix1=i.appendix1,
        human=i.human,
        bands=list(i.bands),
        optima=list(i.optima),
        sensitivity=list(i.sensitivity),
        confirm=list(i.confirm),
        analysis=p.analysis,
        comparison_cfg=p.comparison,
        best_fit=p.figures["best_fit"],
        confirm_keys=p.fit["confirm"],
        report_cfg=p.report,
        replicates=p.replicate_map,
        extra_md=list(i.extra_md),
        out_md=snakemake.output.report,
        out_claims=snakemake.output.claims,
        out_replicates=snakemake.output.replicates,
    )
