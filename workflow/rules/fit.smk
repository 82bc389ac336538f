# Beyond the paper: closed-form grid fit, body-parameter sensitivity and their figures.
# Every rule's params: its stage's settings and code (dipbalance/pipeline/stages.py).


rule fit_grid:
    input:
        human=HUMAN_FILE,
    output:
        grid="results/fit/{body}/grid.parquet",
        optimum="results/fit/{body}/optimum.json",
    log:
        "logs/fit/{body}/grid.log",
    params:
        **settings("fit_grid"),
        body_spec=fit_params,
        code=code("fit_grid"),
    run:
        warm_script("fit_grid.py", input, output, params, wildcards, threads, log)


rule sensitivity:
    input:
        human=HUMAN_FILE,
    output:
        "results/fit/{body}/sensitivity.parquet",
    log:
        "logs/fit/{body}/sensitivity.log",
    params:
        **settings("sensitivity"),
        body_spec=fit_params,
        code=code("sensitivity"),
    run:
        warm_script("sensitivity.py", input, output, params, wildcards, threads, log)


rule fig_fit:
    input:
        grid=expand("results/fit/{body}/grid.parquet", body=FIT_BODIES),
        optimum=expand("results/fit/{body}/optimum.json", body=FIT_BODIES),
    output:
        report(figure_files("fit_grid"), caption="../report/fit_grid.rst", category="Beyond the paper"),
    log:
        "logs/fig_fit.log",
    params:
        **settings("fig_fit"),
        code=code("fig_fit"),
    run:
        warm_script("fig_fit.py", input, output, params, wildcards, threads, log)


rule fig_tornado:
    input:
        sensitivity=expand("results/fit/{body}/sensitivity.parquet", body=FIT_BODIES),
    output:
        report(figure_files("tornado"), caption="../report/tornado.rst", category="Beyond the paper"),
    log:
        "logs/fig_tornado.log",
    params:
        code=code("fig_tornado"),
    run:
        warm_script("fig_tornado.py", input, output, params, wildcards, threads, log)
