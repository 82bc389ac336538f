# Beyond the paper: the closed-form fit of (beta, sigma_r) per human group and per subject, the simulated
# confirmation of each group's optimum, and the bias of the IP estimators against their closed forms.
# No science here (dipbalance.pipeline.groups).
from dipbalance.core.study import pset_id

_BF = config["figures"]["best_fit"]
BIAS_SETS = [pset_id(b, _BF["alpha"], _BF["beta"], _BF["sigma_r"]) for b in FIT_BODIES]


# results/fit/groups/{group}/grid.parquet would also match fit_grid's results/fit/{body}/grid.parquet
ruleorder: group_fit > fit_grid


rule group_fit:
    input:
        human=lambda w: HUMAN_GROUPS[w.group]["file"],
    output:
        grid="<results>/fit/groups/{group}/grid.parquet",
        optimum="<results>/fit/groups/{group}/optimum.json",
    log:
        "<logs>/fit/groups/{group}.log",
    wildcard_constraints:
        group=r"[A-Za-z0-9_\-]+",
    params:
        fit=keys("fit", "alpha refine rmse_f_min scoring groups"),
        controller=keys("controller", "Q"),
        simulation=keys("simulation", "fs"),
        analysis=keys(
            "analysis",
            "f_min f_max f_step bandwidth filter_order window"
            " spectral.fs spectral.window_s spectral.overlap spectral.nfft_factor spectral.f_min spectral.f_max",
        ),
        group=lambda w: group_spec(w.group),
        body_spec=lambda w: group_body(w.group),
        stage=stage("groups.run_group_fit"),
    script:
        "../scripts/stage.py"


rule group_fits:
    input:
        optimum=group_optimum_files(GROUP_NAMES),
        confirm=group_confirm_files(GROUP_NAMES),
        human=[HUMAN_GROUPS[g]["file"] for g in GROUP_NAMES],
    output:
        table=report("<results>/tables/group_fits.csv", caption="../report/group_fits.rst", category="Beyond the paper"),
        figures=report(figure_files("fig_groups"), caption="../report/fig_groups.rst", category="Beyond the paper"),
    log:
        "<logs>/group_fits.log",
    params:
        figures=keys("figures", "style"),
        analysis=keys("analysis", "com_height"),
        names=GROUP_NAMES,
        stage=stage("groups.run_group_fits"),
    script:
        "../scripts/stage.py"


if SUBJECT_GROUPS:

    rule subject_fits:
        input:
            subjects=[HUMAN_GROUPS[g]["subjects"] for g in SUBJECT_GROUPS],
            optimum=group_optimum_files(SUBJECT_GROUPS),
        output:
            fits=report(
                "<results>/tables/subject_fits.csv", caption="../report/subject_fits.rst", category="Beyond the paper"
            ),
            tests="<results>/tables/subject_tests.csv",
            figures=report(
                figure_files("fig_subjects"), caption="../report/fig_subjects.rst", category="Beyond the paper"
            ),
        log:
            "<logs>/subject_fits.log",
        params:
            fit=keys("fit", "alpha refine rmse_f_min scoring groups"),
            controller=keys("controller", "Q"),
            simulation=keys("simulation", "fs"),
            analysis=keys(
                "analysis",
                "f_min f_max f_step bandwidth filter_order window"
                " spectral.fs spectral.window_s spectral.overlap spectral.nfft_factor spectral.f_min spectral.f_max",
            ),
            figures=keys("figures", "style"),
            names=SUBJECT_GROUPS,
            groups={g: group_spec(g) for g in SUBJECT_GROUPS},
            body_specs={HUMAN_GROUPS[g]["body_model"]: group_body(g) for g in SUBJECT_GROUPS},
            stage=stage("groups.run_subject_fits"),
        script:
            "../scripts/stage.py"


rule estimator_bias:
    input:
        trials=expand("<results>/sim/{pset}/trial_{k:02d}.parquet", pset=BIAS_SETS, k=range(N_TRIALS)),
        gains=expand("<results>/gains/{pset}.json", pset=BIAS_SETS),
    output:
        table=report(
            "<results>/tables/estimator_bias.csv", caption="../report/estimator_bias.rst", category="Beyond the paper"
        ),
        figures=report(
            figure_files("fig_estimator_bias"), caption="../report/fig_estimator_bias.rst", category="Beyond the paper"
        ),
    log:
        "<logs>/estimator_bias.log",
    # --set-threads estimator_bias=N filters N bands at a time (the same result; under Snakemake's own executor
    # its BLAS then has N threads, which changes the closed forms' last digits)
    resources:
        mem_mb=3000,  # reads the trials of the best-fit sets
    params:
        analysis=keys(
            "analysis",
            "f_min f_max f_step bandwidth filter_order window"
            " spectral.fs spectral.window_s spectral.overlap spectral.nfft_factor spectral.estimator spectral.f_min"
            " spectral.f_max com_height",
        ),
        figures=keys("figures", "style"),
        simulation=keys("simulation", "base_seed"),  # the seed each trial file must record
        stage=stage("groups.run_estimator_bias"),
    script:
        "../scripts/stage.py"


rule groups_report:
    input:
        **(
            {"subjects": "<results>/tables/subject_fits.csv", "tests": "<results>/tables/subject_tests.csv"}
            if SUBJECT_GROUPS
            else {}
        ),
        fits="<results>/tables/group_fits.csv",
        optimum=group_optimum_files(GROUP_NAMES[:1]),
        bias="<results>/tables/estimator_bias.csv",
    output:
        md="<results>/report/groups.md",
    log:
        "<logs>/groups_report.log",
    params:
        stage=stage("groups.write_groups_report"),
    script:
        "../scripts/stage.py"


REPORT_SECTIONS.append("<results>/report/groups.md")  # a section of results/report/reproduction.md
