"""
simulation
----------

Stage 3, deformation: the multi-layer physical model (skin membrane, muscles, skull) that turns
recipes into skin offsets (:func:`usd_autorig.simulation.model.simulate_expressions`).
"""
