# Band-wise IP per set, study tables, closed-form curves and Appendix 1.


rule ip:
    input:
        trials=trial_files,
        gains="<results>/gains/{pset}.json",
    output:
        bands="<results>/ip/{pset}/bands.parquet",
        summary="<results>/ip/{pset}/summary.parquet",
    log:
        "<logs>/ip/{pset}.log",
    resources:
        mem_mb=3000,  # reads the set's trials at once
        runtime=20,
    params:
        analysis=keys("analysis", "f_min f_max f_step bandwidth filter_order window com_height outlier_sd confidence"),
        simulation=keys("simulation", "base_seed"),  # the seed each trial file must record
        stage=stage("analysis.analyse_set"),
    # --set-threads ip=N filters N bands at a time on N cores (the same result)
    script:
        "../scripts/stage.py"


rule tables:
    input:
        summaries=expand("<results>/ip/{pset}/summary.parquet", pset=PSET_IDS),
        human=HUMAN_FILE,
    output:
        summary_csv=report("<results>/tables/ip_summary.csv", caption="../report/ip_summary.rst", category="Tables"),
        summary_parquet="<results>/tables/ip_summary.parquet",
        comparison=report(
            "<results>/tables/human_comparison.csv", caption="../report/human_comparison.rst", category="Tables"
        ),
    log:
        "<logs>/tables.log",
    params:
        analysis=keys("analysis", "f_min f_max f_step"),
        comparison=keys("comparison", "low_window high_window sign ci_method confidence"),
        stage=stage("analysis.build_tables"),
    script:
        "../scripts/stage.py"


rule closed_form:
    input:
        gains=expand("<results>/gains/{pset}.json", pset=PSET_IDS),
    output:
        curves="<results>/closed_form/ip_curves.parquet",
    log:
        "<logs>/closed_form.log",
    params:
        simulation=keys("simulation", "fs sigma2"),
        analysis=keys("analysis", "f_min f_max f_step bandwidth filter_order window"),
        closed_form=keys("closed_form", "f_grid"),
        stage=stage("closed_form.closed_form_curves"),
    script:
        "../scripts/stage.py"


rule appendix1:
    output:
        table="<results>/appendix1/single_pendulum_ip.parquet",
    log:
        "<logs>/appendix1.log",
    params:
        appendix1=keys("appendix1"),
        simulation=keys("simulation", "fs duration base_seed angle_bound"),
        analysis=keys("analysis", "f_min f_max f_step bandwidth filter_order window"),
        closed_form=keys("closed_form", "f_grid"),
        body=keys(f"body_models.{config['appendix1']['body_model']}"),
        stage=stage("appendix1.appendix1_table"),
    script:
        "../scripts/stage.py"


rule spectral:
    input:
        trials=trial_files,
        gains="<results>/gains/{pset}.json",
    output:
        trials="<results>/ip/{pset}/spectral_trials.parquet",
        summary="<results>/ip/{pset}/spectral.parquet",
    log:
        "<logs>/spectral/{pset}.log",
    resources:
        mem_mb=3000,  # as rule ip
        runtime=20,
    params:
        analysis=keys(
            "analysis",
            "spectral.fs spectral.window_s spectral.overlap spectral.nfft_factor spectral.estimator spectral.f_min"
            " spectral.f_max com_height confidence",
        ),
        simulation=keys("simulation", "base_seed"),  # the seed each trial file must record
        stage=stage("spectral.analyse_set_spectral"),
    script:
        "../scripts/stage.py"


if SPECTRAL:

    rule spectral_tables:
        input:
            summaries=expand("<results>/ip/{pset}/spectral.parquet", pset=PSET_IDS),
        output:
            csv=report(
                "<results>/tables/spectral_summary.csv", caption="../report/spectral_summary.rst", category="Tables"
            ),
            parquet="<results>/tables/spectral_summary.parquet",
        log:
            "<logs>/spectral_tables.log",
        params:
            stage=stage("spectral.build_spectral_table"),
        script:
            "../scripts/stage.py"
