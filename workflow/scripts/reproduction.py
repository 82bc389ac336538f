"""Rule reproduction: the claim-by-claim reproduction report and claims.csv."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.report import ReportInputs, ReportOutputs, reproduction_report

i, p, o = snakemake.input, snakemake.params, snakemake.output
with job_log(snakemake):
    reproduction_report(
        ReportInputs(
            comparison=i.comparison,
            summary=i.summary,
            curves=i.curves,
            appendix1=i.appendix1,
            human=i.human,
            bands=list(i.bands),
            optima=list(i.optima),
            sensitivity=list(i.sensitivity),
            confirm=list(i.confirm),
            replicates=list(i.replicates),
            sections=list(i.extra_md),
        ),
        ReportOutputs(md=o.report, claims=o.claims, replicates=o.replicates),
        analysis=p.analysis,
        comparison_cfg=p.comparison,
        best_fit=p.figures["best_fit"],
        confirm_keys=p.fit["confirm"],
        report_cfg=p.report,
    )
