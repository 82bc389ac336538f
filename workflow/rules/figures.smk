# One rule and one script per figure of the paper.
# Every rule's params: its stage's settings and code (dipbalance/pipeline/stages.py).


rule fig4:
    input:
        summary="results/tables/ip_summary.parquet",
        comparison="results/tables/human_comparison.csv",
        curves="results/closed_form/ip_curves.parquet",
        human=HUMAN_FILE,
    output:
        report(figure_files("fig4"), caption="../report/fig4.rst", category="Figures"),
    log:
        "logs/fig4.log",
    params:
        **settings("fig4"),
        code=code("fig4"),
    run:
        warm_script("fig4.py", input, output, params, wildcards, threads, log)


rule fig5:
    input:
        summary="results/tables/ip_summary.parquet",
        comparison="results/tables/human_comparison.csv",
        curves="results/closed_form/ip_curves.parquet",
    output:
        report(figure_files("fig5"), caption="../report/fig5.rst", category="Figures"),
    log:
        "logs/fig5.log",
    params:
        **settings("fig5"),
        code=code("fig5"),
    run:
        warm_script("fig5.py", input, output, params, wildcards, threads, log)


rule fig6:
    input:
        curves="results/closed_form/ip_curves.parquet",
        summary="results/tables/ip_summary.parquet",
    output:
        report(figure_files("fig6"), caption="../report/fig6.rst", category="Figures"),
    log:
        "logs/fig6.log",
    params:
        **settings("fig6"),
        code=code("fig6"),
    run:
        warm_script("fig6.py", input, output, params, wildcards, threads, log)


rule figA1:
    input:
        table="results/appendix1/single_pendulum_ip.parquet",
    output:
        report(figure_files("figA1"), caption="../report/figA1.rst", category="Figures"),
    log:
        "logs/figA1.log",
    params:
        **settings("figA1"),
        code=code("figA1"),
    run:
        warm_script("figA1.py", input, output, params, wildcards, threads, log)
