# Beyond the paper: closed-form grid fit, body-parameter sensitivity and their figures.


rule fit_grid:
    input:
        human=HUMAN_FILE,
    output:
        grid="<results>/fit/{body}/grid.parquet",
        optimum="<results>/fit/{body}/optimum.json",
    log:
        "<logs>/fit/{body}/grid.log",
    params:
        fit=keys("fit", "alpha rmse_f_min scoring beta_ref refine beta sigma_r"),
        controller=keys("controller", "Q"),
        simulation=keys("simulation", "fs"),
        figures=keys("figures", "best_fit.beta best_fit.sigma_r"),
        analysis=keys("analysis", "f_min f_max f_step bandwidth filter_order window"),
        comparison=keys("comparison", "low_window high_window sign ci_method confidence"),
        body_spec=fit_body,
        stage=stage("fit.run_fit_grid"),
    script:
        "../scripts/stage.py"


rule sensitivity:
    input:
        human=HUMAN_FILE,
    output:
        table="<results>/fit/{body}/sensitivity.parquet",
    log:
        "<logs>/fit/{body}/sensitivity.log",
    params:
        fit=keys("fit", "alpha rmse_f_min scoring beta_ref refine sensitivity_rel refit_beta refit_sigma_r"),
        controller=keys("controller", "Q"),
        simulation=keys("simulation", "fs"),
        figures=keys("figures", "best_fit.beta best_fit.sigma_r"),
        analysis=keys("analysis", "f_min f_max f_step bandwidth filter_order window"),
        comparison=keys("comparison", "low_window high_window sign ci_method confidence"),
        body_spec=fit_body,
        stage=stage("fit.run_sensitivity"),
    script:
        "../scripts/stage.py"


rule fig_fit:
    input:
        grid=expand("<results>/fit/{body}/grid.parquet", body=FIT_BODIES),
        optimum=expand("<results>/fit/{body}/optimum.json", body=FIT_BODIES),
    output:
        figures=report(figure_files("fit_grid"), caption="../report/fit_grid.rst", category="Beyond the paper"),
    log:
        "<logs>/fig_fit.log",
    params:
        comparison=keys("comparison", "low_window high_window"),
        stage=stage("figures.render_heat_map"),
    script:
        "../scripts/stage.py"


rule fig_tornado:
    input:
        sensitivity=expand("<results>/fit/{body}/sensitivity.parquet", body=FIT_BODIES),
    output:
        figures=report(figure_files("tornado"), caption="../report/tornado.rst", category="Beyond the paper"),
    log:
        "<logs>/fig_tornado.log",
    params:
        stage=stage("figures.render_tornado"),
    script:
        "../scripts/stage.py"
