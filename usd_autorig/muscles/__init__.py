"""
muscles
-------

Stage 2, muscles: the typed muscles and skull (:mod:`~usd_autorig.muscles.model`), the muscle
specifications and sphincters, the skull fit, the inference-only predictor, and the layer that
puts them on a head (:func:`usd_autorig.muscles.layer.build_muscles`).
"""
