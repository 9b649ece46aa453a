"""The tracker (paper Sections 3.2-3.4): the loop of Fig. 3, projective texturing, scene flow and
its filter, silhouette rim constraints, segmentation, marker selection and the deformation.

docs/ARCHITECTURE.md has the module map.
"""
