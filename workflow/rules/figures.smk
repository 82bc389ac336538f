# One rule and one script per figure of the paper.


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
        figures=config["figures"],
        comparison=config["comparison"],
        code=source_digest("plots/paper.py", "plots/style.py", "pipeline/figures.py"),
        script=script_digest("fig4.py"),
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
        figures=config["figures"],
        comparison=config["comparison"],
        code=source_digest("plots/paper.py", "plots/style.py", "pipeline/figures.py"),
        script=script_digest("fig5.py"),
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
        figures=config["figures"],
        code=source_digest("plots/paper.py", "plots/style.py", "pipeline/figures.py"),
        script=script_digest("fig6.py"),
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
        figures=config["figures"],
        code=source_digest("plots/paper.py", "plots/style.py", "pipeline/figures.py"),
        script=script_digest("figA1.py"),
    run:
        warm_script("figA1.py", input, output, params, wildcards, threads, log)
