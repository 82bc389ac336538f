# Beyond the paper: closed-form grid fit, body-parameter sensitivity and their figures.


checkpoint fit_grid:
    input:
        human=HUMAN_FILE,
    output:
        grid="results/fit/{body}/grid.parquet",
        optimum="results/fit/{body}/optimum.json",
    log:
        "logs/fit/{body}/grid.log",
    params:
        body_spec=fit_params,
        body_name="{body}",
        fit=FIT_CFG,
        analysis=config["analysis"],
        comparison=config["comparison"],
        fs=config["simulation"]["fs"],
        Q=config["controller"]["Q"],
        code=source_digest(*FIT_SOURCES),
        script=script_digest("fit_grid.py"),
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
        body_spec=fit_params,
        body_name="{body}",
        fit=FIT_CFG,
        analysis=config["analysis"],
        comparison=config["comparison"],
        fs=config["simulation"]["fs"],
        Q=config["controller"]["Q"],
        code=source_digest(*FIT_SOURCES),
        script=script_digest("sensitivity.py"),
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
        comparison=config["comparison"],
        code=source_digest("plots/fit.py", "plots/style.py", "pipeline/figures.py"),
        script=script_digest("fig_fit.py"),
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
        code=source_digest("plots/fit.py", "plots/style.py", "pipeline/figures.py"),
        script=script_digest("fig_tornado.py"),
    run:
        warm_script("fig_tornado.py", input, output, params, wildcards, threads, log)
