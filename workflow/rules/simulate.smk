# Controller design and the seeded trial fan-out: one job per trial of every parameter set.


rule gains:
    output:
        gains="<results>/gains/{pset}.json",
    log:
        "<logs>/gains/{pset}.log",
    wildcard_constraints:
        pset=PSET_PATTERN,
    resources:
        mem_mb=500,
        runtime=5,
    params:
        pset=pset_params,
        body=body_spec,
        controller=keys("controller", "Q"),
        simulation=keys("simulation", "fs"),
        stage=stage("gains.gains"),
    script:
        "../scripts/stage.py"


# A fitted set (fitted/<kind>-<name>[-<key>], FITTED in common.smk): its parameters are its fit's optimum, read
# here from the fit's output; the record's pset is the parameter-set id, which seeds its trials (rule simulate).
rule gains_fitted:
    input:
        source=lambda w: FITTED[w.pset]["source"],
    output:
        gains="<results>/gains/{pset}.json",
    log:
        "<logs>/gains/{pset}.log",
    wildcard_constraints:
        pset=FITTED_PATTERN,
    resources:
        mem_mb=500,
        runtime=5,
    params:
        fitted=fitted_params,
        body=fitted_body,
        controller=keys("controller", "Q"),
        simulation=keys("simulation", "fs"),
        stage=stage("gains.fitted_gains"),
    script:
        "../scripts/stage.py"


# params.simulation holds what one trial depends on (not `trials`: raising it must not rerun the trials there)
rule simulate:
    input:
        gains="<results>/gains/{pset}.json",
    output:
        trial="<results>/sim/{pset}/trial_{trial}.parquet",
    log:
        "<logs>/simulate/{pset}/trial_{trial}.log",
    resources:
        mem_mb=400,
        runtime=5,
    params:
        simulation=keys("simulation", "fs duration sigma2 base_seed angle_bound on_failure"),
        stage=stage("trials.simulate"),
    script:
        "../scripts/stage.py"
