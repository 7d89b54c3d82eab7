"""
io
--

Reading heads and writing files: one loader per format behind :func:`usd_autorig.io.load.load`,
what a file holds (:mod:`~usd_autorig.io.describe`), and atomic, all-or-nothing output
(:mod:`~usd_autorig.io.atomic`).
"""
