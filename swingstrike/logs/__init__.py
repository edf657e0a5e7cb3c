"""The run's MCAP logs, read back: segments, the record reader, decoding from the file's own
schemas, camera fields restored, what a log holds, and recovery of a cut log.

The command-line side (printing, ``swingstrike log info`` / ``log recover``) is
swingstrike.tools.logs; the recorder that writes the logs is procs/recorder.py.
"""
