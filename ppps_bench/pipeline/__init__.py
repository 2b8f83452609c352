"""From a config to tracked results: CLI, preflight checks, pipeline, sweeper, tracking."""
