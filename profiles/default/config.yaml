# Local execution settings; Snakemake reads profiles/default next to the Snakefile by itself.
executor: warm              # the rules' scripts in warm worker processes (workflow/engine; `--executor local`: one
                            # new interpreter per job, as Snakemake ships, the same results more slowly)
logger: [progress]          # one progress line (plain lines when stderr is not a terminal), errors in one line
                            # (workflow/engine/snakemake_logger_plugin_progress; --verbose: Snakemake's own text)
rerun-incomplete: true      # after an interruption, redo what was running instead of stopping
printshellcmds: false
scheduler: greedy           # the default ILP scheduler is slow with thousands of jobs (docs/speed.md)
