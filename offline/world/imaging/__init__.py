"""The camera image and what a detector makes of it: the image formation on top of the renderer
(formation.py) and the detector's measured behaviour on those images (detection_model.py)."""
