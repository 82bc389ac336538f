# Band-wise IP per set, study tables, closed-form curves and Appendix 1.
# Every rule's params: its stage's settings and code (dipbalance/pipeline/stages.py).


rule ip:
    input:
        trials=trial_files,
        gains="results/gains/{pset}.json",
    output:
        bands="results/ip/{pset}/bands.parquet",
        summary="results/ip/{pset}/summary.parquet",
    log:
        "logs/ip/{pset}.log",
    # in the worker pool, as rule gains; --set-threads ip=N filters N bands at a time on N cores, same result
    threads: 0
    resources:
        pool_jobs=1,
    params:
        **settings("ip"),
        code=code("ip"),
    run:
        pooled(
            rule,
            log[0],
            "analyse_set",
            input.trials,
            input.gains,
            params.analysis,
            output.bands,
            output.summary,
            max(threads, 1),
        )


rule tables:
    input:
        summaries=expand("results/ip/{pset}/summary.parquet", pset=PSET_IDS),
        human=HUMAN_FILE,
    output:
        summary_csv=report("results/tables/ip_summary.csv", caption="../report/ip_summary.rst", category="Tables"),
        summary_parquet="results/tables/ip_summary.parquet",
        comparison=report(
            "results/tables/human_comparison.csv", caption="../report/human_comparison.rst", category="Tables"
        ),
    log:
        "logs/tables.log",
    params:
        **settings("tables"),
        code=code("tables"),
    run:
        warm_script("tables.py", input, output, params, wildcards, threads, log)


rule closed_form:
    input:
        gains=expand("results/gains/{pset}.json", pset=PSET_IDS),
    output:
        "results/closed_form/ip_curves.parquet",
    log:
        "logs/closed_form.log",
    params:
        **settings("closed_form"),
        code=code("closed_form"),
    run:
        warm_script("closed_form.py", input, output, params, wildcards, threads, log)


rule appendix1:
    output:
        "results/appendix1/single_pendulum_ip.parquet",
    log:
        "logs/appendix1.log",
    params:
        **settings("appendix1"),
        body=config["body_models"][config["appendix1"]["body_model"]],
        code=code("appendix1"),
    run:
        warm_script("appendix1.py", input, output, params, wildcards, threads, log)


rule spectral:
    input:
        trials=trial_files,
        gains="results/gains/{pset}.json",
    output:
        trials="results/ip/{pset}/spectral_trials.parquet",
        summary="results/ip/{pset}/spectral.parquet",
    log:
        "logs/spectral/{pset}.log",
    threads: 0  # as rule gains
    resources:
        pool_jobs=1,
    params:
        **settings("spectral"),
        code=code("spectral"),
    run:
        pooled(
            rule,
            log[0],
            "analyse_set_spectral",
            input.trials,
            input.gains,
            params.analysis,
            output.trials,
            output.summary,
        )


rule spectral_tables:
    input:
        expand("results/ip/{pset}/spectral.parquet", pset=PSET_IDS),
    output:
        csv="results/tables/spectral_summary.csv",
        parquet="results/tables/spectral_summary.parquet",
    log:
        "logs/spectral_tables.log",
    threads: 0  # as rule gains
    resources:
        pool_jobs=1,
    params:
        code=code("spectral_tables"),
    run:
        pooled(rule, log[0], "build_spectral_table", input, output.csv, output.parquet)
