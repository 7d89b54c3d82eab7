"""
performance
-----------

Performances onto the rig: takes read from Live Link Face CSV, per-frame JSON
weights or a video (MediaPipe's blendshape head), smoothed and calibrated,
written as a UsdSkel ``SkelAnimation`` and a glTF ``weights`` animation.
"""
