# The paper's scale (Section 4): eight 1004x1004 cameras on a circle at 25 fps, a
# template of about 26K triangles, a walk and a skirt sequence of 100 frames.
# The benchmark scale: `snakemake --cores 2 --configfile config/paper.yaml`; `make paper`
# (bench/bench_paper.py) runs it up to Table 1 of both sequences, results/paper.md.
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
# Table 1 as `make paper` affords it: RAWFL, ST-A and ST-AB with DIS, ST-AB with brox (the
# paper's BR) on the first 10 frames only (flow.max_frames). brox costs about 2 s per camera
# and flow pass at 1004x1004 inside the subject's box (11 s on the whole image; bench/bench_flow.py,
# 1 thread): some 5 passes x 8 cameras per frame pair for each of its Step A and Step B, so
# minutes per frame pair where DIS needs seconds. Raise the limit where time allows.
flow:
  max_frames: {brox: 10}
table1:
  reference: dis
  methods: [dis, brox]
