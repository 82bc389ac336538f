# Controller design and the seeded trial fan-out.


rule gains:
    output:
        "results/gains/{pset}.json",
    params:
        pset=pset_params,
        body=body_spec,
        Q=config["controller"]["Q"],
        code=source_digest("model.py", "lqr.py", "stages.py"),
    log:
        "logs/gains/{pset}.log",
    script:
        "../scripts/gains.py"


rule simulate:
    input:
        gains="results/gains/{pset}.json",
    output:
        "results/sim/{pset}/trial_{trial}.parquet",
    params:
        python=PYTHON,
        fs=config["simulation"]["fs"],
        duration=config["simulation"]["duration"],
        sigma2=config["simulation"]["sigma2"],
        seed=config["simulation"]["base_seed"],
        bound=config["simulation"]["angle_bound"],
        on_failure=config["simulation"]["on_failure"],
        code=source_digest("trial.py", "noise.py", "_parquet.py", "_kernel.c", "io.py", "errors.py", "simulate.py",
                           "model.py"),
    log:
        "logs/simulate/{pset}/trial_{trial}.log",
    shell:
        # dipbalance.trial: standard library and the compiled kernel only, so the job starts fast
        "{params.python} -m dipbalance simulate --gains {input.gains} --trial {wildcards.trial}"
        " --fs {params.fs} --duration {params.duration} --sigma2 {params.sigma2}"
        " --base-seed {params.seed} --angle-bound {params.bound} --on-failure {params.on_failure}"
        " --out {output} 2> {log}"
