"""
simulation
----------

Stage 3, deformation: the multi-layer physical model (skin membrane, muscles, skull) that turns
recipes into skin offsets (:func:`usd_autorig.simulation.model.simulate_expressions`).
``model.py`` composes it of one object per part: ``settings``, ``frame``, ``region``,
``face_parts``, ``bones``, ``fields``, ``membrane``, ``system``, ``repair``, ``guard``.
"""
