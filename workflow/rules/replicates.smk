# True replicates (report.replicate_seeds, off by default): the configured sets simulated and analysed
# again under extra base seeds, to compare the spread of each claimed quantity across replicates with
# its bootstrap SE. The same rules as for the study, with the base seed in the path.


wildcard_constraints:
    seed=r"\d+",


# as rule simulate, with the base seed of the path (its params hold no simulation.base_seed)
rule simulate_replicate:
    input:
        gains="<results>/gains/{pset}.json",
    output:
        trial="<results>/replicates/seed={seed}/sim/{pset}/trial_{trial}.parquet",
    log:
        "<logs>/replicates/seed={seed}/simulate/{pset}/trial_{trial}.log",
    resources:
        mem_mb=400,
        runtime=5,
    params:
        simulation=keys("simulation", "fs duration sigma2 angle_bound on_failure"),
        stage=stage("trials.simulate"),
    script:
        "../scripts/stage.py"


# the seed its trial files must record: that of the path, as for simulate_replicate
use rule ip as ip_replicate with:
    input:
        trials=replicate_trial_files,
        gains="<results>/gains/{pset}.json",
    output:
        bands="<results>/replicates/seed={seed}/ip/{pset}/bands.parquet",
        summary="<results>/replicates/seed={seed}/ip/{pset}/summary.parquet",
    log:
        "<logs>/replicates/seed={seed}/ip/{pset}.log",
    params:
        simulation=lambda w: {"base_seed": int(w.seed)},
