# The reproduction report: every quantitative claim of the paper, checked against the outputs,
# with the bootstrap (Monte Carlo) uncertainty of each claimed quantity.


rule reproduction:
    input:
        comparison="<results>/tables/human_comparison.csv",
        summary="<results>/tables/ip_summary.parquet",
        bands=expand("<results>/ip/{pset}/bands.parquet", pset=PSET_IDS),
        curves="<results>/closed_form/ip_curves.parquet",
        appendix1="<results>/appendix1/single_pendulum_ip.parquet",
        human=HUMAN_FILE,
        optima=expand("<results>/fit/{body}/optimum.json", body=FIT_BODIES),
        sensitivity=expand("<results>/fit/{body}/sensitivity.parquet", body=FIT_BODIES),
        confirm=CONFIRM_SETS,
        replicates=REPLICATE_BANDS,
        sections=REPORT_SECTIONS,
    output:
        md=report("<results>/report/reproduction.md", caption="../report/reproduction.rst", category="Reproduction"),
        claims="<results>/tables/claims.csv",
        replicates="<results>/tables/replicates.csv",
    log:
        "<logs>/reproduction.log",
    params:
        analysis=keys("analysis", "f_min f_max f_step outlier_sd"),
        comparison=keys("comparison", "low_window high_window sign ci_method confidence"),
        figures=keys("figures", "best_fit"),
        fit=keys("fit", "confirm"),
        report=keys("report"),
        stage=stage("report.reproduction_report"),
    script:
        "../scripts/stage.py"
