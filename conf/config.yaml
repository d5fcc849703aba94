# gaitlab's primary config: only the defaults list and run-level settings.
# Each plugin group option (gait/interp4, optimiser/hillclimb, ...) comes from the plugin's
# own typed schema, registered under its name; `gaitlab plugins` lists them.
defaults:
  - gaitlab_schema
  - gait: interp4
  - optimiser: bayes
  - fitness: encoder
  - robot: pymunk
  - _self_
  - experiment: null

budget: 100
seed: 0

hydra:
  callbacks:
    # refuses a run folder that cannot be written or already holds a run, before Hydra writes in it
    run_folders:
      _target_: gaitlab.composition.RunFolderGuard
  job:
    name: gaitlab
    chdir: false
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  # The run's log goes to RUN/gaitlab.log; the terminal gets gaitlab's own lines (and warnings).
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stderr
        level: WARNING
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/gaitlab.log   # a map's too (its job is named repertoire)
    root:
      level: INFO
      handlers: [console, file]
    disable_existing_loggers: false
