"""
landmarks
---------

Stage 1, landmarks: the schemes (:mod:`~usd_autorig.landmarks.scheme`), the result type
(:mod:`~usd_autorig.landmarks.result`), MediaPipe detection, the view search and ray casting,
curvature refinement, and the stage itself (:func:`usd_autorig.landmarks.stage.detect_landmarks`).
"""
