# Beyond the paper (its Limitations): feedback delay and sensory noise (config delay_study). The simulated cells
# are ordinary parameter sets (ids ending in _delay=... / _sn=... / _snrw=...) that rules gains, simulate and ip
# make like any other; rule delay_closed_form computes the closed form, the stability and the refit of every
# cell (while the trials run: it needs none of them), and rule delay_effect adds the simulated cells' metrics.
from dipbalance.core.study import DelayStudy

DELAY_CFG = config.get("delay_study")
DELAY_STUDY = DelayStudy.from_config(DELAY_CFG, config["body_models"]) if DELAY_CFG else None
DELAY_SIM_IDS = [p.id for p in DELAY_STUDY.simulated()] if DELAY_STUDY else []


if DELAY_STUDY:

    rule delay_closed_form:
        input:
            human=HUMAN_FILE,
        output:
            cells="<results>/delay/closed_form.parquet",
            curves="<results>/delay/closed_form_curves.parquet",
            margins="<results>/tables/delay_margin.csv",
        log:
            "<logs>/delay/closed_form.log",
        params:
            delay_study=keys("delay_study"),
            simulation=keys("simulation", "fs sigma2"),
            fit=keys("fit", "rmse_f_min scoring beta_ref"),
            controller=keys("controller", "Q"),
            analysis=keys("analysis", "f_min f_max f_step bandwidth filter_order window"),
            comparison=keys("comparison", "low_window high_window sign ci_method confidence"),
            closed_form=keys("closed_form", "f_grid"),
            bodies={b: keys(f"body_models.{b}") for b in DELAY_CFG["body_models"]},
            stage=stage("delay.run_delay_closed_form"),
        script:
            "../scripts/stage.py"

    rule delay_effect:
        input:
            human=HUMAN_FILE,
            cells="<results>/delay/closed_form.parquet",
            curves="<results>/delay/closed_form_curves.parquet",
            summaries=expand("<results>/ip/{pset}/summary.parquet", pset=DELAY_SIM_IDS),
        output:
            csv=report(
                "<results>/tables/delay_effect.csv", caption="../report/delay_effect.rst", category="Beyond the paper"
            ),
            parquet="<results>/tables/delay_effect.parquet",
            curves="<results>/delay/ip_curves.parquet",
        log:
            "<logs>/delay/effect.log",
        params:
            analysis=keys("analysis", "f_min f_max f_step"),
            comparison=keys("comparison", "low_window high_window sign ci_method confidence"),
            fit=keys("fit", "rmse_f_min"),
            stage=stage("delay.run_delay_effect"),
        script:
            "../scripts/stage.py"

    rule fig_delay:
        input:
            table="<results>/tables/delay_effect.parquet",
            curves="<results>/delay/ip_curves.parquet",
        output:
            figures=report(
                figure_files("delay_effect"), caption="../report/delay_figure.rst", category="Beyond the paper"
            ),
        log:
            "<logs>/delay/figure.log",
        params:
            figures=keys("figures", "style"),
            stage=stage("delay.render_delay_figure"),
        script:
            "../scripts/stage.py"

    rule delay_report:
        input:
            table="<results>/tables/delay_effect.parquet",
            margins="<results>/tables/delay_margin.csv",
        output:
            md="<results>/report/delay.md",
        log:
            "<logs>/delay/report.log",
        params:
            stage=stage("delay.write_delay_report"),
        script:
            "../scripts/stage.py"

    REPORT_SECTIONS.append("<results>/report/delay.md")  # a section of results/report/reproduction.md
