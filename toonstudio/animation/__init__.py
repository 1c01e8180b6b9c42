"""Key poses and in-betweens (issue 16): a rig from the model's parts (rig.py), the pose of a
keyframe drawing found by silhouette registration (register.py), interpolated frames
(inbetween.py) and a skinned, animated glTF (gltf.py).

Layer: above core, nurbs, reconstruction and render (like io); nothing below imports it.
"""
