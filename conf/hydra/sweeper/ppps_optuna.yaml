# ppps-bench's Optuna sweeper (ppps_bench.pipeline.sweeper.StudySweeper): n_trials is the
# study's total budget across reruns and workers; dead workers' trials are failed by heartbeat.
defaults:
  - sampler: tpe
_target_: ppps_bench.pipeline.sweeper.StudySweeper
direction: minimize     # minimize | maximize
storage: null           # sqlite:///... or postgresql://user:password@host/db; null = in memory
study_name: null
n_trials: 20            # COMPLETE trials of the study in all, whoever runs them
n_jobs: 1               # trials launched at once by this worker
max_failure_rate: 0.0
heartbeat_interval: 10  # s between heartbeats of a running trial
grace_period: 30        # s without a heartbeat before a trial counts as dead
params: null
custom_search_space: null
