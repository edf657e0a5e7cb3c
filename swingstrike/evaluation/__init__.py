"""Evaluation: what judges and shows the simulated stand from its truth, beside the pipeline.

The one place (with its processes, procs/experiment.py and procs/scene.py) allowed to read
the simulator's truth: the trials' verdicts and summary (``trials``, ``summary``) and the
3D scene for Foxglove (``scene``). The pipeline packages never import it.
"""
