# A study of one's own recordings alone: the two shipped text recordings (tests/data/recordings/), one person a
# group, both legs of each. No section of the paper's study is needed; every recordings key left out takes the
# schema's default (config/README.md, "A study of your own"). Run it with
#   snakemake --configfile config/examples/my_recordings.yaml --cores 2
# Its outputs go to studies/my_recordings/ (pathvars), beside the default study's results/.
pathvars:
  results: studies/my_recordings/results
  logs: studies/my_recordings/logs
recordings:
  fit:                      # a coarse grid (the default is the post-stroke study's 24,192 cells)
    beta: [0.1, 0.3, 0.7, 1.6, 3.0]
    sigma_r: [0.1, 0.5, 0.9, 2.0]
    omega: [-0.9, -0.5, 0.0, 0.5, 0.9]
    n_boot: 20
  comparison: {paired: null, reference: null}   # one person a group: nothing to compare
  reliability: {enabled: false}                 # one trial a person
  groups:
    stroke:
      files:
        glob: "tests/data/recordings/Stroke*.txt"
        pattern: '(?P<subject>Stroke \d+)\.txt'
        heights: config/examples/my_recordings_heights.txt
        subject_label: "{subject}"
      format: text
      columns:
        paretic: {fap: "paretic Fap (N)", fvert: "paretic Fvert (N)", cop: "paretic CPap (m)"}
        non-paretic: {fap: "non-paretic Fap (N)", fvert: "non-paretic Fvert (N)", cop: "non-paretic CPap (m)"}
      body: {mass_kg: 80.0, height_m: 1.525}
      source: "tests/data/recordings/Stroke 3.txt"
    control:
      files:
        glob: "tests/data/recordings/Control*.txt"
        pattern: '(?P<subject>Control \d+) trial (?P<trial>\d+)\.txt'
        heights: config/examples/my_recordings_heights.txt
        subject_label: "{subject}"
      format: text
      columns:
        dominant: {fap: "dominant Fap (N)", fvert: "dominant Fvert (N)", cop: "dominant CPap (m)"}
        non-dominant: {fap: "non-dominant Fap (N)", fvert: "non-dominant Fvert (N)", cop: "non-dominant CPap (m)"}
      body: {height_m: 1.6}   # heights only: the mass of recordings.mass_bmi (22 kg/m2) x 1.6^2 m2 = 56.3 kg
      source: "tests/data/recordings/Control 4 trial 0.txt"
