# The reproduction report: every quantitative claim of the paper, checked against the outputs.


rule reproduction:
    input:
        comparison="results/tables/human_comparison.csv",
        summary="results/tables/ip_summary.parquet",
        curves="results/closed_form/ip_curves.parquet",
        appendix1="results/appendix1/single_pendulum_ip.parquet",
        human=config["human_data"],
        optima=expand("results/fit/{body}/optimum.json", body=FIT_BODIES),
        sensitivity=expand("results/fit/{body}/sensitivity.parquet", body=FIT_BODIES),
        confirm=confirm_sets,
    output:
        report("results/report/reproduction.md", caption="../report/reproduction.rst", category="Reproduction"),
    params:
        analysis=config["analysis"],
        comparison=config["comparison"],
        best_fit=config["figures"]["best_fit"],
        confirm=config["fit"]["confirm"],
        code=source_digest("reproduction.py", "stats.py"),
    log:
        "logs/reproduction.log",
    script:
        "../scripts/reproduction.py"
