"""The run's MCAP logs, written and read back: the writer and what it writes per sample,
segments, the record reader, decoding from the file's own schemas, camera fields restored,
what a log holds, and recovery of a cut log.

The command-line side (printing, ``swingstrike log info`` / ``log recover``) is
swingstrike.tools.logs; the recorder process that writes the logs (``writer``, ``samples``)
is procs/recorder.py.
"""
