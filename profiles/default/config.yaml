# Local execution settings; Snakemake reads profiles/default next to the Snakefile by itself.
rerun-incomplete: true      # after an interruption, redo what was running instead of stopping
printshellcmds: false
