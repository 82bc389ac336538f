# Beyond the paper: force-plate recordings in (config recordings). Per group: each leg-record's IP ratio
# per band (and the records left out under on_bad_record: skip), then the three-parameter (beta, sigma_r, omega) fit of the group's and each subject's curve; then the
# study tables with the comparisons between groups, the figure and the report section (the post-stroke study).
# No science here (dipbalance.pipeline.recordings, dipbalance.pipeline.poststroke).
if RECORDINGS:

    rule recording_ip:
        input:
            records=lambda w: recording_files(w.group),
        output:
            ip="<results>/recordings/{group}/ip_trials.parquet",
            skipped="<results>/recordings/{group}/skipped.csv",
        log:
            "<logs>/recordings/{group}/ip.log",
        wildcard_constraints:
            group=r"[A-Za-z0-9_\-]+",
        params:
            recordings=keys("recordings", "estimator on_bad_record"),
            group=lambda w: recording_spec(w.group),
            stage=stage("recordings.run_recording_ip"),
        script:
            "../scripts/stage.py"

    rule recording_fit:
        input:
            ip="<results>/recordings/{group}/ip_trials.parquet",
        output:
            fit="<results>/recordings/{group}/fit.csv",
            subjects="<results>/recordings/{group}/subject_fits.csv",
            curve="<results>/recordings/{group}/curve.parquet",
        log:
            "<logs>/recordings/{group}/fit.log",
        wildcard_constraints:
            group=r"[A-Za-z0-9_\-]+",
        params:
            recordings=keys("recordings", "fit estimator.com_height_factor"),
            body=lambda w: recording_body(w.group),
            body_spec=lambda w: recording_body_spec(w.group),
            stage=stage("recordings.run_recording_fit"),
        script:
            "../scripts/stage.py"

    if SIMULATION:

        # The group's fitted set (fitted/recording-<group>: its fit's beta, sigma_r, omega, alpha =
        # recordings.fit.alpha, the group's body) simulated through the trial path (rules gains_fitted, simulate) and
        # analysed with the recordings' estimator: the simulated confirmation of the fitted closed form (a study with
        # config simulation).
        rule recording_sim:
            input:
                trials=lambda w: fitted_trial_files(fitted_set_id("recording", w.group)),
                gains=lambda w: f"<results>/gains/{fitted_set_id('recording', w.group)}.json",
            output:
                table="<results>/recordings/{group}/simulated.parquet",
            log:
                "<logs>/recordings/{group}/simulated.log",
            wildcard_constraints:
                group=r"[A-Za-z0-9_\-]+",
            params:
                recordings=keys("recordings", "estimator"),
                body=lambda w: recording_body(w.group),
                body_spec=lambda w: recording_body_spec(w.group),
                simulation=keys("simulation", "base_seed"),  # the seed each trial file must record
                stage=stage("recordings.run_recording_sim"),
            script:
                "../scripts/stage.py"

    rule poststroke_tables:
        input:
            ip=recording_outputs("ip_trials.parquet"),
            fits=recording_outputs("fit.csv"),
            subjects=recording_outputs("subject_fits.csv"),
            simulated=recording_outputs("simulated.parquet") if SIMULATION else [],
            skipped=recording_outputs("skipped.csv"),
        output:
            ip=report(
                "<results>/tables/recording_ip.csv", caption="../report/recording_ip.rst", category="Beyond the paper"
            ),
            fits=report(
                "<results>/tables/poststroke_fits.csv",
                caption="../report/poststroke_fits.rst",
                category="Beyond the paper",
            ),
            subjects="<results>/tables/poststroke_subject_fits.csv",
            comparisons="<results>/tables/poststroke_comparisons.csv",
            skipped="<results>/tables/recording_skipped.csv",
            curve="<results>/tables/recording_curve.csv",
        log:
            "<logs>/recordings/tables.log",
        params:
            recordings=keys("recordings", "comparison"),
            names=REC_NAMES,
            stage=stage("poststroke.poststroke_tables"),
        script:
            "../scripts/stage.py"

    rule fig_poststroke:
        input:
            ip="<results>/tables/recording_ip.csv",
            fits="<results>/tables/poststroke_fits.csv",
            subjects="<results>/tables/poststroke_subject_fits.csv",
            curves=recording_outputs("curve.parquet"),
            simulated=recording_outputs("simulated.parquet") if SIMULATION else [],
        output:
            figures=report(
                figure_files("fig_poststroke"), caption="../report/fig_poststroke.rst", category="Beyond the paper"
            ),
        log:
            "<logs>/recordings/figure.log",
        params:
            figures=keys("figures", "style"),
            stage=stage("poststroke.poststroke_figure"),
        script:
            "../scripts/stage.py"

    rule fig_records:
        input:
            ip="<results>/tables/recording_ip.csv",
            curve="<results>/tables/recording_curve.csv",
        output:
            figures=report(
                figure_files("fig_records"), caption="../report/fig_records.rst", category="Beyond the paper"
            ),
        log:
            "<logs>/recordings/records_figure.log",
        params:
            figures=keys("figures", "style"),
            stage=stage("poststroke.records_figure"),
        script:
            "../scripts/stage.py"

    rule poststroke_report:
        input:
            fits="<results>/tables/poststroke_fits.csv",
            subjects="<results>/tables/poststroke_subject_fits.csv",
            comparisons="<results>/tables/poststroke_comparisons.csv",
            skipped="<results>/tables/recording_skipped.csv",
        output:
            md="<results>/report/poststroke.md",
        log:
            "<logs>/recordings/report.log",
        params:
            recordings=keys("recordings", "comparison.confidence poststroke mass_bmi"),
            sources=keys("recordings.groups", [f"{g}.source" for g in REC_NAMES]),
            masses=STUDY.masses_from_height,  # the groups' masses taken from their heights (recordings.mass_bmi)
            stage=stage("poststroke.write_poststroke_report"),
        script:
            "../scripts/stage.py"

    REPORT_SECTIONS.append("<results>/report/poststroke.md")  # a section of results/report/reproduction.md
