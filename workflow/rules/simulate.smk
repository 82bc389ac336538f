# Controller design and the seeded trial fan-out. Both run in Snakemake's own process (`run:` under
# --force-use-threads, set in the profiles), so the library is imported once per workflow run.
# Every rule's params: its stage's settings and code (dipbalance/pipeline/stages.py).


rule gains:
    output:
        "results/gains/{pset}.json",
    log:
        "logs/gains/{pset}.log",
    wildcard_constraints:
        pset=PSET_PATTERN,
    params:
        **settings("gains"),
        pset=pset_params,
        body=body_spec,
        code=code("gains"),
    run:
        from dipbalance.io import logged
        from dipbalance.pipeline.gains import gains_for_set

        logged(
            log[0],
            gains_for_set,
            params.pset,
            params.body,
            params.controller["Q"],
            output[0],
            fs=params.simulation["fs"],
        )


# A fitted set (fitted/<kind>-<name>[-<key>], FITTED in common.smk): its parameters are its fit's optimum, read
# here from the fit's output; the record's pset is the parameter-set id, which seeds its trials (rule simulate).
rule gains_fitted:
    input:
        source=lambda w: FITTED[w.pset]["source"],
    output:
        "results/gains/{pset}.json",
    log:
        "logs/gains/{pset}.log",
    wildcard_constraints:
        pset=FITTED_PATTERN,
    params:
        **settings("gains_fitted"),
        fitted=fitted_params,
        body=lambda w: dict(FITTED[w.pset]["body_spec"]),
        code=code("gains_fitted"),
    run:
        from dipbalance.io import logged
        from dipbalance.pipeline.gains import fitted_gains

        logged(
            log[0],
            fitted_gains,
            wildcards.pset,
            {**params.fitted, "source": input.source},
            params.body,
            params.controller["Q"],
            output[0],
            fs=params.simulation["fs"],
        )


# params.simulation holds what one trial depends on (not `trials`: raising it must not rerun the trials there)
rule simulate:
    input:
        gains="results/gains/{pset}.json",
    output:
        "results/sim/{pset}/trial_{trial}.parquet",
    log:
        "logs/simulate/{pset}/trial_{trial}.log",
    params:
        **settings("simulate"),
        code=code("simulate"),
    run:
        from dipbalance.io import logged
        from dipbalance.pipeline.trials import simulate_to_file

        logged(log[0], simulate_to_file, input.gains, int(wildcards.trial), params.simulation, output[0])
