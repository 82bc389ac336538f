# Controller design and the seeded trial fan-out. Like rules ip and spectral, their jobs are `run:` blocks
# (on Snakemake's threads: --force-use-threads, set in the profiles) that hand their one library call to a
# pool of --cores long-lived worker processes (rules/common.smk: pooled; docs/speed.md).
# Every rule's params: its stage's settings and code (dipbalance/pipeline/stages.py).


rule gains:
    output:
        "results/gains/{pset}.json",
    log:
        "logs/gains/{pset}.log",
    wildcard_constraints:
        pset=PSET_PATTERN,
    threads: 0  # no core of Snakemake's count: it runs in the worker pool (rules/common.smk: pooled)
    resources:
        pool_jobs=1,
    params:
        **settings("gains"),
        pset=pset_params,
        body=body_spec,
        code=code("gains"),
    run:
        pooled(
            rule,
            log[0],
            "gains_for_set",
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
    threads: 0  # as rule gains
    resources:
        pool_jobs=1,
    params:
        **settings("gains_fitted"),
        fitted=fitted_params,
        body=lambda w: dict(FITTED[w.pset]["body_spec"]),
        code=code("gains_fitted"),
    run:
        pooled(
            rule,
            log[0],
            "fitted_gains",
            wildcards.pset,
            {**params.fitted, "source": str(input.source)},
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
    threads: 0  # as rule gains
    resources:
        pool_jobs=1,
    params:
        **settings("simulate"),
        code=code("simulate"),
    run:
        pooled(rule, log[0], "simulate_to_file", input.gains, int(wildcards.trial), params.simulation, output[0])
