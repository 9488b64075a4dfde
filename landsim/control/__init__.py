"""Control: the baseline landing autopilot's guidance laws and inner loops
(:mod:`~landsim.control.baseline`), shared by the baseline controller
(``policies/baseline.py``) and the Gymnasium env's observation (its glide-path
reference) and attitude action mode (its inner loops).
"""
