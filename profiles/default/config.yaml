# Local execution settings; Snakemake reads profiles/default next to the Snakefile by itself.
rerun-incomplete: true      # after an interruption, redo what was running instead of stopping
printshellcmds: false
scheduler: greedy           # the default ILP scheduler took 109 s for 1,680 trivial jobs, greedy 26 s (docs/speed.md)
# Every rule is a `run:` job, and these then run in this process: gains, simulate, ip and spectral right here,
# the rules with a script in processes forked from a forkserver that has imported the library once
# (dipbalance/pipeline/runner.py); the compiled loops release the GIL (docs/speed.md)
force-use-threads: true
