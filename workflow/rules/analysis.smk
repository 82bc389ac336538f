# Band-wise IP per set, study tables, closed-form curves and Appendix 1.


rule ip:
    input:
        trials=trial_files,
        gains="results/gains/{pset}.json",
    output:
        bands="results/ip/{pset}/bands.parquet",
        summary="results/ip/{pset}/summary.parquet",
    # the band filters are ~0.7 s of a ~2-s job (imports and reading are the rest), so one thread keeps
    # the other cores on trials; --set-threads ip=N filters N bands at a time, with the same result
    threads: 1
    params:
        analysis=config["analysis"],
        code=source_digest("ip.py", "stats.py"),
    log:
        "logs/ip/{pset}.log",
    script:
        "../scripts/ip.py"


rule tables:
    input:
        summaries=expand("results/ip/{pset}/summary.parquet", pset=PSET_IDS),
        human=config["human_data"],
    output:
        summary_csv=report("results/tables/ip_summary.csv", caption="../report/ip_summary.rst", category="Tables"),
        summary_parquet="results/tables/ip_summary.parquet",
        comparison=report("results/tables/human_comparison.csv", caption="../report/human_comparison.rst",
                          category="Tables"),
    params:
        analysis=config["analysis"],
        comparison=config["comparison"],
        code=source_digest("stats.py"),
    log:
        "logs/tables.log",
    script:
        "../scripts/tables.py"


rule closed_form:
    input:
        gains=expand("results/gains/{pset}.json", pset=PSET_IDS),
    output:
        "results/closed_form/ip_curves.parquet",
    params:
        fs=config["simulation"]["fs"],
        analysis=config["analysis"],
        f_grid=config["closed_form"]["f_grid"],
        code=source_digest("closed_form.py", "model.py", "ip.py", "fit.py"),
    log:
        "logs/closed_form.log",
    script:
        "../scripts/closed_form.py"


rule appendix1:
    output:
        "results/appendix1/single_pendulum_ip.parquet",
    params:
        body=config["body_models"][config["appendix1"]["body_model"]],
        body_name=config["appendix1"]["body_model"],
        alphas=config["appendix1"]["alpha"],
        trials=config["appendix1"]["trials"],
        sigma=config["appendix1"]["sigma"],
        sim=config["simulation"],
        analysis=config["analysis"],
        f_grid=config["closed_form"]["f_grid"],
        code=source_digest("model.py", "simulate.py", "ip.py", "closed_form.py", "lqr.py"),
    log:
        "logs/appendix1.log",
    script:
        "../scripts/appendix1.py"
