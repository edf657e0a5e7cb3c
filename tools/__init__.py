"""Command-line tools: run, replay, log, calibrate, bench, schema generation."""
