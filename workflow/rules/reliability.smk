# Beyond the paper: test-retest reliability of the IP of one recording group's repeated trials (config
# recordings.reliability; off with enabled: false). The group's records cut to each trial length and analysed with
# each IP definition studied (recordings.reliability.definitions, on the settings of recordings.estimator), the mean
# CoP velocity of the same cuts; each leg-record's three-parameter fit; the ICC tables, the figure and the report
# section. No science here (dipbalance.pipeline.reliability).
RELIABILITY = RECORDINGS["reliability"] if RECORDINGS and RECORDINGS["reliability"]["enabled"] else None

if RELIABILITY:
    REL_GROUP = RELIABILITY["group"]
    REL_DIR = f"<results>/recordings/{REL_GROUP}"
    # what the tables and the report read of recordings.reliability (not the group: theirs is in the tables)
    REL_KEYS = (
        "reliability.trial_lengths reliability.n_boot reliability.seed reliability.confidence reliability.targets"
    )
    REL_TABLES = ["<results>/tables/reliability.csv", "<results>/tables/reliability_curve.csv"]
    # the legs of the records' curves (dipbalance.pipeline.recordings.leg_signals): the group's, or their sum; one
    # fit job per leg, so that the fits, the longest step, share the cores
    REL_LEGS = ["sum"] if RECORDINGS["estimator"]["legs"] == "sum" else list(REC_GROUPS[REL_GROUP]["columns"])

    rule reliability_records:
        input:
            records=recording_files(REL_GROUP),
        output:
            curves=f"{REL_DIR}/reliability_curves.parquet",
            sway=f"{REL_DIR}/reliability_sway.parquet",
        log:
            f"<logs>/recordings/{REL_GROUP}/reliability_records.log",
        params:
            recordings=keys(
                "recordings",
                "estimator on_bad_record reliability.group reliability.trial_lengths reliability.definitions",
            ),
            group=recording_spec(REL_GROUP),
            stage=stage("reliability.run_reliability_records"),
        script:
            "../scripts/stage.py"

    rule reliability_fits:
        input:
            curves=f"{REL_DIR}/reliability_curves.parquet",
        output:
            table=f"{REL_DIR}/reliability_fits/{{leg}}.parquet",
        log:
            f"<logs>/recordings/{REL_GROUP}/reliability_fits/{{leg}}.log",
        wildcard_constraints:
            leg="|".join(re.escape(leg) for leg in REL_LEGS),
        params:
            recordings=keys(
                "recordings", "fit estimator.com_height_factor estimator.estimator reliability.trial_lengths"
            ),
            body=recording_body(REL_GROUP),
            body_spec=recording_body_spec(REL_GROUP),
            stage=stage("reliability.run_reliability_fits"),
        script:
            "../scripts/stage.py"

    rule reliability_tables:
        input:
            curves=f"{REL_DIR}/reliability_curves.parquet",
            sway=f"{REL_DIR}/reliability_sway.parquet",
            fits=[f"{REL_DIR}/reliability_fits/{leg}.parquet" for leg in REL_LEGS],
        output:
            bands=report(REL_TABLES[0], caption="../report/reliability.rst", category="Beyond the paper"),
            curve=report(REL_TABLES[1], caption="../report/reliability_curve.rst", category="Beyond the paper"),
            measures="<results>/tables/reliability_measures.csv",
        log:
            "<logs>/recordings/reliability_tables.log",
        params:
            recordings=keys("recordings", REL_KEYS),
            stage=stage("reliability.run_reliability_tables"),
        script:
            "../scripts/stage.py"

    rule fig_reliability:
        input:
            bands="<results>/tables/reliability.csv",
            curve="<results>/tables/reliability_curve.csv",
            measures="<results>/tables/reliability_measures.csv",
        output:
            figures=report(
                figure_files("fig_reliability"), caption="../report/fig_reliability.rst", category="Beyond the paper"
            ),
        log:
            "<logs>/recordings/reliability_figure.log",
        params:
            figures=keys("figures", "style"),
            recordings=keys("recordings", "reliability.targets"),
            stage=stage("reliability.reliability_figure"),
        script:
            "../scripts/stage.py"

    rule reliability_report:
        input:
            bands="<results>/tables/reliability.csv",
            curve="<results>/tables/reliability_curve.csv",
            measures="<results>/tables/reliability_measures.csv",
        output:
            md="<results>/report/reliability.md",
        log:
            "<logs>/recordings/reliability_report.log",
        params:
            recordings=keys("recordings", REL_KEYS),
            source=keys(f"recordings.groups.{REL_GROUP}", "source"),
            stage=stage("reliability.write_reliability_report"),
        script:
            "../scripts/stage.py"

    REPORT_SECTIONS.append("<results>/report/reliability.md")  # a section of results/report/reproduction.md
