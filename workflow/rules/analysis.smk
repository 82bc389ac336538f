# Band-wise IP per set, study tables, closed-form curves and Appendix 1.


rule ip:
    input:
        trials=trial_files,
        gains="results/gains/{pset}.json",
    output:
        bands="results/ip/{pset}/bands.parquet",
        summary="results/ip/{pset}/summary.parquet",
    log:
        "logs/ip/{pset}.log",
    # --set-threads ip=N filters N bands at a time (the compiled filter releases the GIL), same result
    threads: 1
    params:
        analysis=config["analysis"],
        code=source_digest("core/_kernel.c", "core/ip.py", "core/stats.py", "io.py", "pipeline/analysis.py"),
    run:
        from dipbalance.io import logged
        from dipbalance.pipeline.analysis import analyse_set

        logged(
            log[0], analyse_set, input.trials, input.gains, params.analysis, output.bands, output.summary, threads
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
        analysis=config["analysis"],
        comparison=config["comparison"],
        code=source_digest("core/stats.py", "io.py", "pipeline/analysis.py"),
        script=script_digest("tables.py"),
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
        fs=config["simulation"]["fs"],
        sigma2=config["simulation"]["sigma2"],
        analysis=config["analysis"],
        f_grid=config["closed_form"]["f_grid"],
        code=source_digest(
            "core/closed_form.py", "core/delay.py", "core/model.py", "core/ip.py", "pipeline/closed_form.py"
        ),
        script=script_digest("closed_form.py"),
    run:
        warm_script("closed_form.py", input, output, params, wildcards, threads, log)


rule appendix1:
    output:
        "results/appendix1/single_pendulum_ip.parquet",
    log:
        "logs/appendix1.log",
    params:
        body=config["body_models"][config["appendix1"]["body_model"]],
        body_name=config["appendix1"]["body_model"],
        alphas=config["appendix1"]["alpha"],
        trials=config["appendix1"]["trials"],
        sigma=config["appendix1"]["sigma"],
        sim=config["simulation"],
        analysis=config["analysis"],
        f_grid=config["closed_form"]["f_grid"],
        code=source_digest(
            "core/model.py",
            "core/simulate.py",
            "core/noise.py",
            "core/ip.py",
            "core/closed_form.py",
            "core/lqr.py",
            "pipeline/appendix1.py",
        ),
        script=script_digest("appendix1.py"),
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
    params:
        analysis=config["analysis"],
        code=source_digest("core/spectral.py", "core/bands.py", "core/stats.py", "io.py", "pipeline/analysis.py"),
    run:
        from dipbalance.io import logged
        from dipbalance.pipeline.analysis import analyse_set_spectral

        logged(
            log[0], analyse_set_spectral, input.trials, input.gains, params.analysis, output.trials, output.summary
        )


rule spectral_tables:
    input:
        expand("results/ip/{pset}/spectral.parquet", pset=PSET_IDS),
    output:
        csv="results/tables/spectral_summary.csv",
        parquet="results/tables/spectral_summary.parquet",
    log:
        "logs/spectral_tables.log",
    params:
        code=source_digest("io.py", "pipeline/analysis.py"),
    run:
        from dipbalance.io import logged
        from dipbalance.pipeline.analysis import build_spectral_table

        logged(log[0], build_spectral_table, input, output.csv, output.parquet)
