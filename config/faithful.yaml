# The paper's method as published, without meshtrack's additions: layer it over
# any config, e.g.
#   snakemake --cores 2 --configfile config/config.yaml config/faithful.yaml
# (later files override earlier ones). Every key is documented in config/schema.yaml.
track:
  predict: 0.0                # start each pair from X_t
  background: plate           # the rendering over the clean plate
  coarse: {iterations: 0}     # no rigid silhouette step before the flow
  reference: {every: 0}       # no pass with the texture of frame 0
  relight: {enabled: false}   # textures keep the shading of their frame
  aperture: {prior_m: 0.0}    # the flow as measured, textured or not
  filter:
    tolerance_px: 1.0
    camera_tolerance: 0       # valid only inside the silhouettes of all cameras
    max_step_m: 0.0           # no bound on a displacement
    fill_invalid: false       # invalid displacements are zeroed
    accept_closer: false      # valid only if the displaced vertex ends inside
    robust: 0.0               # the plain normalised convolution
  silhouette: {weight: 0.0, pull: 0.0}   # flow rows only in the scene flow
markers:
  max_step_a_overlap: null   # tsc and mov on every frame of Step A
step_b:
  dense_weight: 0.0           # markers are the only positional constraints
  local_rotations: 0          # the markers' blended rotations only
refine:                       # the paper's Laplacian touch-up of the aligned scan, flow only
  dense_weight: 0.0
  silhouette_weight: 0.0
  tolerance_px: 1.0
  camera_tolerance: 0
flow: {methods: [brox]}
report: {methods: [brox]}
