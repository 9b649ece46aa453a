# The paper's scale (Section 4): eight 1004x1004 cameras on a circle at 25 fps, a
# template of about 26K triangles, a walk and a skirt sequence of 100 frames.
# The benchmark scale: `snakemake --cores 2 --configfile config/paper.yaml`.
# About 20 MB per frame of dataset (frames, silhouettes and flows of 8 cameras).
sequences:
  walk:
    synthetic: {motion: walk, clothing: none, seed: 1}
  skirt:
    synthetic: {motion: walk, clothing: skirt, seed: 2}
synthetic:
  frames: 100
  fps: 25
  template: {faces: 26000}
  cameras: {count: 8, resolution: [1004, 1004]}
  # the paper's model wears very uniform colours, which makes optical flow hard
  texture: {richness: 0.4}
