# One rule and one script per figure of the paper.


rule fig4:
    input:
        summary="<results>/tables/ip_summary.parquet",
        comparison="<results>/tables/human_comparison.csv",
        curves="<results>/closed_form/ip_curves.parquet",
        human=HUMAN_FILE,
    output:
        report(figure_files("fig4"), caption="../report/fig4.rst", category="Figures"),
    log:
        "<logs>/fig4.log",
    params:
        figures=keys("figures", "style best_fit body_model"),
        comparison=keys("comparison", "low_window high_window sign ci_method confidence"),
        code=code("fig4.py"),
    script:
        "../scripts/fig4.py"


rule fig5:
    input:
        summary="<results>/tables/ip_summary.parquet",
        comparison="<results>/tables/human_comparison.csv",
        curves="<results>/closed_form/ip_curves.parquet",
    output:
        report(figure_files("fig5"), caption="../report/fig5.rst", category="Figures"),
    log:
        "<logs>/fig5.log",
    params:
        figures=keys("figures", "style best_fit body_model"),
        comparison=keys("comparison", "low_window high_window sign ci_method confidence"),
        code=code("fig5.py"),
    script:
        "../scripts/fig5.py"


rule fig6:
    input:
        curves="<results>/closed_form/ip_curves.parquet",
        summary="<results>/tables/ip_summary.parquet",
    output:
        report(figure_files("fig6"), caption="../report/fig6.rst", category="Figures"),
    log:
        "<logs>/fig6.log",
    params:
        figures=keys("figures", "style best_fit body_model"),
        code=code("fig6.py"),
    script:
        "../scripts/fig6.py"


rule figA1:
    input:
        table="<results>/appendix1/single_pendulum_ip.parquet",
    output:
        report(figure_files("figA1"), caption="../report/figA1.rst", category="Figures"),
    log:
        "<logs>/figA1.log",
    params:
        figures=keys("figures", "style"),
        code=code("figA1.py"),
    script:
        "../scripts/figA1.py"
