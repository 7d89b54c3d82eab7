"""
training
--------

Training and evaluation, never on the rig path: datasets of rigged heads, ground-truth muscle
templates, the scikit-learn estimator (:class:`~usd_autorig.training.estimator.MusclePredictor`),
evaluation and calibration of the expression library. Needs the ``train`` extra.
"""
