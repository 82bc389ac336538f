# One rule and one script per figure of the paper.


rule fig4:
    input:
        summary="<results>/tables/ip_summary.parquet",
        comparison="<results>/tables/human_comparison.csv",
        curves="<results>/closed_form/ip_curves.parquet",
        human=HUMAN_FILE,
    output:
        figures=report(figure_files("fig4"), caption="../report/fig4.rst", category="Figures"),
    log:
        "<logs>/fig4.log",
    params:
        figures=keys("figures", "style best_fit body_model"),
        comparison=keys("comparison", "low_window high_window sign ci_method confidence"),
        stage=stage("figures.render_fig4"),
    script:
        "../scripts/stage.py"


rule fig5:
    input:
        summary="<results>/tables/ip_summary.parquet",
        comparison="<results>/tables/human_comparison.csv",
        curves="<results>/closed_form/ip_curves.parquet",
    output:
        figures=report(figure_files("fig5"), caption="../report/fig5.rst", category="Figures"),
    log:
        "<logs>/fig5.log",
    params:
        figures=keys("figures", "style best_fit body_model"),
        comparison=keys("comparison", "low_window high_window sign ci_method confidence"),
        stage=stage("figures.render_fig5"),
    script:
        "../scripts/stage.py"


rule fig6:
    input:
        curves="<results>/closed_form/ip_curves.parquet",
        summary="<results>/tables/ip_summary.parquet",
    output:
        figures=report(figure_files("fig6"), caption="../report/fig6.rst", category="Figures"),
    log:
        "<logs>/fig6.log",
    params:
        figures=keys("figures", "style best_fit body_model"),
        stage=stage("figures.render_fig6"),
    script:
        "../scripts/stage.py"


rule figA1:
    input:
        table="<results>/appendix1/single_pendulum_ip.parquet",
    output:
        figures=report(figure_files("figA1"), caption="../report/figA1.rst", category="Figures"),
    log:
        "<logs>/figA1.log",
    params:
        figures=keys("figures", "style"),
        stage=stage("figures.render_figA1"),
    script:
        "../scripts/stage.py"
