"""Rule appendix1: single inverted pendulum IP for several controllers (Appendix 1)."""

from dipbalance_workflow.script import job_log

from dipbalance.pipeline.appendix1 import appendix1_table

p = snakemake.params
sim, a1 = p.simulation, p.appendix1
with job_log(snakemake):
    appendix1_table(
        p.body,
        a1["body_model"],
        a1["alpha"],
        a1["trials"],
        sim["fs"],
        sim["duration"],
        a1["sigma"],
        sim["base_seed"],
        sim["angle_bound"],
        p.analysis,
        p.closed_form["f_grid"],
        snakemake.output[0],
    )
