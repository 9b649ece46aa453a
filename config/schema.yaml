$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  meshtrack configuration. Every stage has a section of its own; its keys reach
  the stage's rule through params, so changing one re-runs that stage and what
  depends on it, nothing else. A sequence may override any stage key in its own
  entry (sequences.<name>.<stage>.<key>), deep-merged over the top-level section.
type: object
additionalProperties: false
required: [sequences]
properties:
  sequences:
    description: >
      The sequences to process, by name (the <seq> of every output path). Each
      is either a dataset folder on disk (path) or a synthetic sequence that the
      synthesize stage writes to datasets/<name>/ (synthetic).
    type: object
    minProperties: 1
    propertyNames:
      pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
    additionalProperties:
      type: object
      additionalProperties: false
      properties:
        path:
          description: A dataset folder per DATASET.md (read-only to the pipeline).
          type: string
        synthetic:
          description: Overrides of the top-level synthetic section for this sequence.
          type: object
        check:
          description: Per-sequence overrides of the check section.
          type: object
        silhouettes:
          description: Per-sequence overrides of the silhouettes section.
          type: object
        hull:
          description: Per-sequence overrides of the hull section.
          type: object
        align:
          description: Per-sequence overrides of the align section.
          type: object
      oneOf:
        - required: [path]
        - required: [synthetic]
  check:
    description: The check stage (results/<seq>/check.json).
    type: object
    default: {}
    additionalProperties: false
    properties:
      decode_all:
        description: >
          Decode every frame and background plate (slow but finds corrupt files
          before tracking starts). Off: only file headers and sizes are checked.
        type: boolean
        default: true
      min_cameras:
        description: Fewest cameras a sequence may have (scene flow needs two per vertex).
        type: integer
        minimum: 2
        default: 2
  silhouettes:
    description: >
      The silhouettes stage (results/<seq>/silhouettes/<camera>/<frame>.png): background
      subtraction against the clean plates with Horprasert-style brightness and
      chromaticity distortions (meshtrack/silhouette.py), one job per camera.
      Intensity thresholds are in 0-255 units.
    type: object
    default: {}
    additionalProperties: false
    properties:
      source:
        description: >
          auto: the dataset's own silhouettes/ when it ships them, background subtraction
          otherwise; background: always subtract; dataset: require the shipped silhouettes.
        enum: [auto, background, dataset]
        default: auto
      k_chroma:
        description: >
          Chromaticity threshold = background mode + k_chroma * spread of the chromaticity
          distortion over the camera's frames (spread equals the noise sigma for Gaussian noise).
        type: number
        exclusiveMinimum: 0
        default: 4.0
      k_chroma_weak:
        description: >
          Weak chromaticity threshold = mode + k_chroma_weak * spread: pixels above it count as
          subject where they connect to confident subject pixels (hysteresis); null switches
          hysteresis off.
        type: [number, "null"]
        default: 2.0
      k_brightness:
        description: Brightness threshold = |mode| + k_brightness * spread of the brightness difference.
        type: number
        exclusiveMinimum: 0
        default: 4.0
      threshold_chroma:
        description: Fixed chromaticity threshold for every camera (0-255 units); null estimates it per camera.
        type: [number, "null"]
        default: null
      threshold_brightness:
        description: Fixed brightness threshold for every camera (0-255 units); null estimates it per camera.
        type: [number, "null"]
        default: null
      min_threshold:
        description: Floor of both estimated thresholds (0-255 units), for noise-free or compressed images.
        type: number
        minimum: 0
        default: 4.0
      shadow_min_brightness:
        description: >
          Darkest brightness ratio (frame / plate) still taken for a shadow on the background;
          darker pixels of the plate's chromaticity are subject.
        type: number
        minimum: 0
        maximum: 1
        default: 0.45
      shadow_weak_brightness:
        description: >
          Pixels darker than this brightness ratio (and significantly darker than the plate)
          count as subject where they connect to confident subject pixels (hysteresis); set it
          below the darkest shadows of the studio; null switches it off.
        type: [number, "null"]
        minimum: 0
        maximum: 1
        default: 0.6
      highlight_max_brightness:
        description: >
          Brightness ratio above which a pixel brighter than the plate (by more than the
          brightness threshold) is subject; 1 takes every significant brightening for subject.
        type: number
        minimum: 1
        default: 1.0
      estimate_frames:
        description: How many frames, spread over the sequence, the per-camera thresholds are estimated from.
        type: integer
        minimum: 1
        default: 5
      median_size:
        description: >
          Median filter (pixels, odd) against speckle; 0 or 1 switches it off (the default:
          isolated false pixels are dropped as small components, pinholes filled as holes).
        type: integer
        minimum: 0
        default: 0
      close_radius:
        description: Radius (pixels) of a morphological closing after the median filter; 0 switches it off.
        type: integer
        minimum: 0
        default: 0
      keep_component_fraction:
        description: Connected components smaller than this fraction of the largest are dropped.
        type: number
        minimum: 0
        maximum: 1
        default: 0.02
      fill_holes_fraction:
        description: >
          Holes (background not connected to the image border) smaller than this fraction of the
          subject's area are filled; larger ones are real gaps (between arm and body). 0: no filling.
        type: number
        minimum: 0
        default: 0.01
      min_area_fraction:
        description: A silhouette covering less of the image than this is an error (empty view).
        type: number
        minimum: 0
        default: 0.0005
      max_area_fraction:
        description: A silhouette covering more of the image than this is an error (wrong plate, lighting change).
        type: number
        maximum: 1
        default: 0.9
      max_background_difference:
        description: >
          A camera whose typical (modal) frame-to-plate colour difference exceeds this (0-255
          units; sensor noise gives a few) is an error: its plate does not fit its frames.
        type: number
        exclusiveMinimum: 0
        default: 20.0
  hull:
    description: >
      The hull stage (results/<seq>/hull/000000.ply and .json): the visual hull of frame 0 by
      voxel carving, meshed with marching cubes (meshtrack/hull.py).
    type: object
    default: {}
    additionalProperties: false
    properties:
      resolution:
        description: Voxel size in metres.
        type: number
        exclusiveMinimum: 0
        default: 0.01
      tolerance:
        description: >
          A voxel is kept when it is inside the silhouettes of all cameras but this many, so
          one bad mask (a limb missed against a similar background) does not cut the hull;
          0 is the strict visual hull. At least 2 cameras must remain.
        type: integer
        minimum: 0
        maximum: 2
        default: 1
      margin_px:
        description: >
          Silhouettes are grown by this many pixels before carving; 0.5 makes the hull hold the
          subject although masks only sample pixel centres.
        type: number
        minimum: 0
        default: 0.5
      keep_component_fraction:
        description: Hull components with fewer voxels than this fraction of the largest are dropped.
        type: number
        minimum: 0
        maximum: 1
        default: 0.05
      padding:
        description: Voxels added around the bounding volume of the silhouettes' cones.
        type: integer
        minimum: 1
        default: 2
      coarse_factor:
        description: >
          Carve coarse to fine: sample the field every this many voxels first and evaluate full
          resolution only near the surface (same result, faster); 1 evaluates every voxel.
        type: integer
        minimum: 1
        default: 4
      max_voxels:
        description: A bounding volume needing more voxels than this is an error (unconstrained cones).
        type: integer
        minimum: 1
        default: 40000000
  align:
    description: >
      The align stage (results/<seq>/align/scan_aligned.ply, transform.json, overlay/<camera>.png):
      the similarity from the scan's frame to the world, by principal axes, ICP with scale
      (open3d) and a silhouette-overlap refinement (meshtrack/align.py).
    type: object
    default: {}
    additionalProperties: false
    properties:
      samples:
        description: Points sampled uniformly over the scan's and the hull's surfaces for ICP.
        type: integer
        minimum: 100
        default: 4000
      max_scale_ratio:
        description: >
          The scan's size may differ from the hull's by at most this factor either way; beyond
          it the stage stops (scan in millimetres?).
        type: number
        minimum: 1
        default: 3.0
      icp_distances:
        description: ICP correspondence distances, coarse to fine, as fractions of the hull's RMS radius.
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 1
        default: [0.3, 0.12, 0.05]
      icp_iterations:
        description: ICP iterations per correspondence distance.
        type: integer
        minimum: 1
        default: 40
      coarse_size:
        description: >
          Image size (cells along the longer side, by an integer downsampling factor) at which
          the 24 candidate orientations are compared.
        type: integer
        minimum: 16
        default: 128
      refine:
        description: Refine the similarity by minimising the silhouette overlap error in all cameras.
        type: boolean
        default: true
      refine_levels:
        description: >
          Image sizes of the refinement levels, coarse to fine, in cells along the longer side
          (each level downsamples by the integer factor nearest to it; 1004 px -> 1/8, 1/4).
        type: array
        items: {type: integer, minimum: 16}
        default: [128, 256]
      refine_step:
        description: Metres of surface motion per unit of the refinement's parameters (sets the simplex).
        type: number
        exclusiveMinimum: 0
        default: 0.01
      refine_max_evaluations:
        description: Objective evaluations per refinement level (Nelder-Mead).
        type: integer
        minimum: 10
        default: 400
      seed:
        description: Seed of the surface sampling.
        type: integer
        default: 0
  resources:
    description: >
      Per-rule resources, sized from measurements at the paper's scale
      (8 cameras of 1004x1004, 26K triangles). threads is an upper bound; the
      scheduler may give fewer with --cores.
    type: object
    default: {}
    additionalProperties:
      type: object
      additionalProperties: false
      properties:
        threads: {type: integer, minimum: 1}
        mem_mb: {type: integer, minimum: 1}
        runtime: {description: minutes, type: integer, minimum: 1}
