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
      is either a dataset folder on disk (path), a synthetic sequence that the
      synthesize stage writes to datasets/<name>/ (synthetic), or a capture (videos
      or image folders and a calibration) that the ingest stage writes to
      datasets/<name>/ (capture).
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
        capture:
          description: The capture of this sequence, over the top-level capture section (see there).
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
        refine:
          description: Per-sequence overrides of the refine section.
          type: object
        flow:
          description: Per-sequence overrides of the flow section.
          type: object
        track:
          description: Per-sequence overrides of the track section.
          type: object
        markers:
          description: Per-sequence overrides of the markers section.
          type: object
        step_b:
          description: Per-sequence overrides of the step_b section.
          type: object
        evaluate:
          description: Per-sequence overrides of the evaluate section.
          type: object
        table1:
          description: Per-sequence overrides of the table1 section.
          type: object
        report:
          description: Per-sequence overrides of the report section.
          type: object
        export:
          description: Per-sequence overrides of the export section.
          type: object
      oneOf:
        - required: [path]
        - required: [synthetic]
        - required: [capture]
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
  evaluate:
    description: >
      The evaluate stage: metrics of a tracked motion (results/<seq>/<method>/<variant>/metrics.json
      and per_frame.csv): vertex error against ground truth (when the dataset has it), volume
      change, mesh quality MQLT, silhouette overlap error E_ov, iterations and run time.
    type: object
    default: {}
    additionalProperties: false
    properties:
      silhouettes:
        description: >
          The silhouettes E_ov is measured against. stage: the silhouettes stage's masks
          (results/<seq>/silhouettes/), what the tracker saw; the only choice for real
          captures. ground_truth: a synthetic dataset's exact masks
          (ground_truth/silhouettes/), which separates tracking error from segmentation error.
        enum: [stage, ground_truth]
        default: stage
      motions:
        description: >
          Motions to evaluate and report that the track stage does not make, as
          "<method>/<variant>": path of a motion.npz (docs/FORMATS.md format; a relative path is
          relative to the working directory), e.g. another tracker's result or a run kept
          from elsewhere. Such an entry replaces results/<seq>/<method>/<variant>/motion.npz
          as the evaluation's (and report's) input; the track stage is not run for it.
        type: object
        propertyNames:
          pattern: "^[A-Za-z0-9_]+/(rawfl|step_a|step_b)$"
        additionalProperties: {type: string}
        default: {}
  table1:
    description: >
      The paper's Table 1 and Figs. 5 and 6 for a sequence (results/<seq>/table1.md,
      table1.csv, fig5.png, fig6.png): RAWFL, ST-A and ST-AB with the reference flow method,
      and ST-AB with every other flow method, our figures beside the paper's.
    type: object
    default: {}
    additionalProperties: false
    properties:
      reference:
        description: The flow method of the RAWFL / ST-A / ST-AB rows and of Fig. 6 (the paper's BR).
        type: string
        default: brox
      methods:
        description: >
          Flow methods with an ST-AB row (and a curve in Fig. 5). Empty: brox, ba, lk (the
          paper's three) followed by every other method the flow section lists (flow.methods).
        type: array
        items: {type: string, pattern: "^[A-Za-z0-9_]+$"}
        default: []
  report:
    description: >
      The report of a tracked sequence (results/<seq>/<method>/report/): Fig.-7 panels, an
      overlay video per camera, the animated glTF, per-frame PLYs, one NPZ and index.html.
    type: object
    default: {}
    additionalProperties: false
    properties:
      methods:
        description: >
          Flow methods whose report (and the evaluation it shows) the default target
          (rule all, make run) builds. A report of any other method is the target
          results/<seq>/<method>/report. dis is the fast default (about 8 s per
          frame at the paper's scale on 2 cores, and the most accurate tracker here);
          brox is the paper's BR (about 5x slower).
        type: array
        items: {type: string, pattern: "^[A-Za-z0-9_]+$"}
        default: [dis]
      variant:
        description: The tracking variant the report shows (step_b is the paper's full method ST-AB).
        enum: [rawfl, step_a, step_b]
        default: step_b
      frames:
        description: >
          Frames (0-based; negative counts from the end) that get Fig.-7 panels. Empty:
          panel_count frames evenly spread from the first to the last.
        type: array
        items: {type: integer}
        default: []
      panel_count:
        description: How many frames get panels when frames is empty.
        type: integer
        minimum: 1
        default: 4
      cameras:
        description: "Cameras that get panels. Empty: every camera."
        type: array
        items: {type: string}
        default: []
      video:
        description: Write an overlay video per camera over the whole sequence (video/<camera>.mp4).
        type: boolean
        default: true
      video_cameras:
        description: "Cameras that get a video. Empty: every camera."
        type: array
        items: {type: string}
        default: []
      video_scale:
        description: Size of the videos relative to the input frames.
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 1.0
      preview_width:
        description: >
          Width in pixels of the animated WebP preview of each video shown inline in
          index.html (browsers do not play the mp4v codec). 0: no previews.
        type: integer
        minimum: 0
        default: 320
      glb_normals:
        description: >
          Store smooth vertex normals and their per-frame changes in tracked.glb (smooth
          shading that follows the motion; about doubles the file). Off: viewers shade flat.
        type: boolean
        default: true
      contour_px:
        description: "Outline thickness in pixels in panels and videos. 0: about 1/400 of the image size."
        type: integer
        minimum: 0
        default: 0
      silhouettes:
        description: >
          Also draw the video silhouette's outline (the masks evaluate.silhouettes names) in
          panels and videos, so a glance shows where mesh and subject part.
        type: boolean
        default: true
      player:
        description: >
          The 3D player in index.html (player/: the pinned three.js bundle the set-up builds,
          the mesh frames in player/data.js, each camera's frames behind the mesh). Without
          the bundle (set-up run without npm) the page says so and has no player.
        type: boolean
        default: true
      player_frame_width:
        description: >
          Width in pixels of the input frames the player shows behind the mesh in a
          capture camera's view (player/frames/<camera>/<frame>.jpg). 0: no frames.
        type: integer
        minimum: 0
        default: 640
      player_max_mb:
        description: >
          Largest player/data.js in MB (the mesh as 16-bit positions, 6 bytes per vertex per
          frame, base64). A longer sequence's player shows every n-th frame; the page says so.
        type: number
        exclusiveMinimum: 0
        default: 64
  export:
    description: >
      The export files of a tracked sequence (meshtrack.export.formats.write_exports), written into
      its report folder and, by the export stage alone, into results/<seq>/<method>/export/
      (README "Opening the exports"). Point caches and OBJ are Y up in metres, the subject
      on the ground at the origin; the USD stage keeps world coordinates under a root
      prim holding that placement.
    type: object
    default: {}
    additionalProperties: false
    properties:
      formats:
        description: >
          Which files to write. glb: animated glTF (tracked.glb, or chunks, see
          glb_max_frames); npz: tracked.npz; ply: meshes/<frame>.ply; pc2 and mdd: the
          point caches tracked.pc2 / tracked.mdd with the template tracked.obj they play
          on (Blender's Mesh Cache modifier); usd: tracked.usdc, the time-sampled mesh and
          the capture cameras.
        type: array
        items: {enum: [glb, npz, ply, pc2, mdd, usd]}
        uniqueItems: true
        default: [glb, npz, ply, pc2, mdd, usd]
      glb_max_frames:
        description: >
          Longest sequence written as a single tracked.glb (one morph target per frame).
          A longer one is split into glb/tracked_<first>-<last>.glb of at most this many
          frames each, every chunk a standalone animation from time 0 (at 4K vertices
          with normals a 100-frame chunk is about 10 MB); the report says which was done.
        type: integer
        minimum: 1
        default: 100
      usd_normals:
        description: Store time-sampled per-vertex normals in tracked.usdc (smooth shading; about doubles the file).
        type: boolean
        default: true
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
  flow:
    description: >
      The optical-flow stage (meshtrack.imaging.flow): forward flow frame t -> t+1 of
      every camera, results/<seq>/flow/<method>/<camera>/<frame>.exr, and its
      end-point error against ground truth (results/<seq>/flow/<method>/epe.json)
      for sequences that have ground-truth flow. One sub-section per method
      holds that method's parameters; only that sub-section reaches the method's
      jobs, so changing it re-runs that method's flows (and what uses them).
      Intensities are 0..255 throughout.
    type: object
    default: {}
    additionalProperties: false
    properties:
      methods:
        description: >
          The methods `rule all` computes (and scores, where ground truth
          exists) for every sequence. The tracking stages request the flows
          of their own <method> whatever this list says.
        type: array
        items: {enum: [brox, deepflow, ba, lk, dis, farneback, tvl1, rlof]}
        uniqueItems: true
        default: [dis]
      max_frames:
        description: >
          Frames per flow method (a meshtrack addition, docs/METHOD.md "Frame limits"): a method
          named here is used on the first N frames of the sequence only, so that an
          expensive one (brox at 1004x1004 costs minutes per camera and frame pair) can be
          compared on a few frames while the others track the whole sequence, e.g.
          {brox: 5}. Its flow jobs compute frame pairs 0..N-2 only; its RAWFL, Step A,
          markers and Step B track N frames; its evaluations, Table 1 rows (the frames
          column) and Fig. 5/6 curves cover those N frames. A limit beyond the sequence is
          the whole sequence; a method not named here uses every frame. Changing a limit
          re-runs that method's tracking and what follows it, nothing else.
        type: object
        default: {}
        additionalProperties: false
        properties:
          brox: {description: Frames brox is used on., type: integer, minimum: 2}
          deepflow: {description: Frames deepflow is used on., type: integer, minimum: 2}
          ba: {description: Frames ba is used on., type: integer, minimum: 2}
          lk: {description: Frames lk is used on., type: integer, minimum: 2}
          dis: {description: Frames dis is used on., type: integer, minimum: 2}
          farneback: {description: Frames farneback is used on., type: integer, minimum: 2}
          tvl1: {description: Frames tvl1 is used on., type: integer, minimum: 2}
          rlof: {description: Frames rlof is used on., type: integer, minimum: 2}
      roi_dilation_px:
        description: >
          Where the subject is (a meshtrack addition, docs/METHOD.md): each frame
          pair's flow is computed inside the union of the silhouettes stage's masks
          of t and t+1 grown by this many pixels, on its bounding box plus the
          flow's 40 px context margin, and is NaN outside that grown union (the
          EXR stays full size). The flow jobs then wait for the silhouettes.
          0: the whole images, no silhouettes needed.
        type: integer
        minimum: 0
        default: 24
      brox:
        description: >
          Brox et al. 2004 (the paper's BR): coarse-to-fine warping pyramid
          around OpenCV's VariationalRefinement, which minimises
          delta*Psi(brightness) + gamma*Psi(gradient constancy) +
          alpha*Psi(smoothness), Psi(s^2) = sqrt(s^2 + eps^2). Grey input.
          The defaults are OpenCV's DeepFlow (same scheme and weights), here tunable.
        type: object
        default: {}
        additionalProperties: false
        properties:
          alpha: {description: Smoothness weight (VariationalRefinement's alpha; DeepFlow uses 4)., type: number, exclusiveMinimum: 0, default: 4.0}
          delta: {description: Brightness-constancy weight (DeepFlow uses 1/6)., type: number, minimum: 0, default: 0.16666666666666666}
          gamma: {description: Gradient-constancy weight (DeepFlow uses 5/3; 0 drops the term)., type: number, minimum: 0, default: 1.6666666666666667}
          scale_factor: {description: "Size ratio of consecutive pyramid levels (Brox's eta). 0.8 with level_sigma 1.5 is about 4x faster and as accurate on large smoothly moving texture, but under-estimates small objects moving over a static background (few levels to accumulate the motion).", type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.95}
          min_size: {description: Levels are added while both sides stay above this (px)., type: integer, minimum: 4, default: 25}
          fixed_point_iterations: {description: Outer fixed-point (warping / lagged non-linearity) iterations per level., type: integer, minimum: 1, default: 5}
          sor_iterations: {description: Red-black SOR sweeps per fixed-point iteration., type: integer, minimum: 1, default: 25}
          omega: {description: SOR relaxation factor., type: number, exclusiveMinimum: 0, exclusiveMaximum: 2, default: 1.6}
          presmooth_sigma: {description: Gaussian pre-smoothing of both images (px; 0 = none)., type: number, minimum: 0, default: 0.6}
          level_sigma: {description: "Gaussian blur (px) before each pyramid downscale (0 = DeepFlow's plain cascade of linear resizes; use about 1.5 with scale_factor 0.8).", type: number, minimum: 0, default: 0.0}
      deepflow:
        description: >
          OpenCV's DeepFlow (cv2.optflow.createOptFlow_DeepFlow): the Brox-like
          variational scheme with fixed parameters, no matching step. Grey
          input. It has no parameters.
        type: object
        default: {}
        additionalProperties: false
        properties: {}
      ba:
        description: >
          A Black & Anandan 1996 stand-in (the paper's BA): meshtrack's own
          numpy implementation of the robust model with Lorentzian data and
          4-neighbour smoothness penalties, optimised by graduated
          non-convexity (quadratic to Lorentzian), coarse-to-fine warping and
          IRLS with red-black SOR. Not the authors' code. Grey input; one core.
        type: object
        default: {}
        additionalProperties: false
        properties:
          lambda: {description: Smoothness weight relative to the data term., type: number, exclusiveMinimum: 0, default: 0.06}
          sigma_d: {description: Lorentzian scale of the data term (intensity units)., type: number, exclusiveMinimum: 0, default: 3.0}
          sigma_s: {description: Lorentzian scale of the smoothness term (px of flow difference between neighbours)., type: number, exclusiveMinimum: 0, default: 0.03}
          gnc_stages: {description: "Graduated non-convexity stages: the penalty goes from quadratic (first) to Lorentzian (last); 1 = Lorentzian only.", type: integer, minimum: 1, default: 3}
          pyramid_factor: {description: Size ratio of pyramid levels in the first (quadratic) stage., type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5}
          gnc_pyramid_factor: {description: Size ratio of pyramid levels in the later GNC stages., type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.8}
          gnc_pyramid_levels: {description: Pyramid levels of the later GNC stages (1 = full resolution only)., type: integer, minimum: 1, default: 2}
          min_size: {description: Levels are added while both sides stay above this (px)., type: integer, minimum: 4, default: 16}
          warps: {description: Warping (re-linearisation) iterations per pyramid level., type: integer, minimum: 1, default: 3}
          irls_iterations: {description: Re-weightings of the robust penalties per warp., type: integer, minimum: 1, default: 1}
          sor_iterations: {description: Red-black SOR sweeps per re-weighting., type: integer, minimum: 1, default: 10}
          omega: {description: SOR relaxation factor., type: number, exclusiveMinimum: 0, exclusiveMaximum: 2, default: 1.9}
          max_update: {description: Largest flow change (px) per warp (clipped)., type: number, exclusiveMinimum: 0, default: 1.0}
          median_size: {description: "Median filter of the flow after each warp (0, 3 or 5 px; Sun et al.'s 'classic' trick, not part of BA).", enum: [0, 3, 5], default: 0}
          presmooth_sigma: {description: Gaussian pre-smoothing of both images (px; 0 = none)., type: number, minimum: 0, default: 0.0}
      lk:
        description: >
          Dense pyramidal Lucas-Kanade (the paper's local LK):
          cv2.calcOpticalFlowPyrLK at every pixel centre. Grey input. Pixels
          where LK fails (too little texture) get NaN.
        type: object
        default: {}
        additionalProperties: false
        properties:
          window: {description: Side (px) of the square integration window., type: integer, minimum: 3, default: 15}
          levels: {description: Pyramid levels above full resolution., type: integer, minimum: 0, default: 3}
          iterations: {description: Most Gauss-Newton iterations per level., type: integer, minimum: 1, default: 30}
          epsilon: {description: Stop when the update is below this (px)., type: number, exclusiveMinimum: 0, default: 0.01}
          min_eigen: {description: Smallest normalised eigenvalue of the structure tensor; below it LK fails (NaN)., type: number, minimum: 0, default: 0.0001}
      dis:
        description: >
          OpenCV's DIS (Kroeger et al. 2016: inverse-search patches,
          densification, variational refinement). Grey input. A preset, then
          every key that is not null overrides the preset's value.
        type: object
        default: {}
        additionalProperties: false
        properties:
          preset: {description: "Base preset (ultrafast, fast, medium).", enum: [ultrafast, fast, medium], default: medium}
          finest_scale:
            description: >
              Finest pyramid level computed (0 = full resolution, the default; medium's own is 1,
              fast's 2); null = the preset's. At a coarser level DIS underestimates the
              sub-pixel motions the tracker's later iterations and a weakly textured surface
              measure (a 0.3 px shift of a 2-grey-level texture: 0.21 px at level 1, 0.26 px at
              level 0), and the tracked surface lags a little more at every frame pair
              (docs/METHOD.md 1c). auto (a meshtrack addition): the coarsest level, no coarser
              than the preset's, at which the subject (the longer side of the flow mask's
              bounding box; of the image without a mask) still measures auto_min_px: faster on
              large images (level 1 at 1004 px, 3.6 times faster than level 0), at that cost.
            oneOf:
              - {type: integer, minimum: 0}
              - {type: "null"}
              - {enum: [auto]}
            default: 0
          auto_min_px: {description: "With finest_scale auto: pixels the subject's longer side keeps at the finest level.", type: number, exclusiveMinimum: 0, default: 200.0}
          patch_size: {description: "Patch side (px; presets 8); null = preset.", type: [integer, "null"], minimum: 2, default: null}
          patch_stride: {description: "Stride between patches (px; medium 3, fast 4); null = preset.", type: [integer, "null"], minimum: 1, default: null}
          gradient_descent_iterations: {description: "Inverse-search iterations per patch (medium 25, fast 16); null = preset.", type: [integer, "null"], minimum: 1, default: null}
          variational_refinement_iterations: {description: "Variational refinement iterations per level (0 = none; presets 5, ultrafast 0); null = preset.", type: [integer, "null"], minimum: 0, default: null}
          variational_refinement_alpha: {description: "Refinement smoothness weight (preset 20); null = preset.", type: [number, "null"], minimum: 0, default: null}
          variational_refinement_delta: {description: "Refinement brightness weight (preset 5); null = preset.", type: [number, "null"], minimum: 0, default: null}
          variational_refinement_gamma: {description: "Refinement gradient weight (preset 10); null = preset.", type: [number, "null"], minimum: 0, default: null}
          use_mean_normalization: {description: "Normalise patch means (robust to brightness change; preset true); null = preset.", type: [boolean, "null"], default: null}
          use_spatial_propagation: {description: "Propagate good patch matches to neighbours (preset true); null = preset.", type: [boolean, "null"], default: null}
      farneback:
        description: >
          OpenCV's Farneback flow (local polynomial expansion, no global
          regulariser). Grey input.
        type: object
        default: {}
        additionalProperties: false
        properties:
          pyr_scale: {description: Size ratio of pyramid levels., type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5}
          levels: {description: Pyramid levels (1 = full resolution only)., type: integer, minimum: 1, default: 5}
          window: {description: Averaging window (px); larger is more robust and blurrier., type: integer, minimum: 3, default: 15}
          iterations: {description: Iterations per pyramid level., type: integer, minimum: 1, default: 3}
          poly_n: {description: Neighbourhood (px) of the polynomial expansion (5 or 7)., enum: [5, 7], default: 5}
          poly_sigma: {description: "Gaussian sigma of the polynomial expansion (1.1 for poly_n 5, 1.5 for 7).", type: number, exclusiveMinimum: 0, default: 1.1}
          gaussian_window: {description: Gaussian instead of box averaging window., type: boolean, default: false}
      tvl1:
        description: >
          OpenCV's Dual TV-L1 (Zach et al. 2007, Sanchez et al. 2012): L1
          brightness constancy, total-variation smoothness. Grey input; slow.
        type: object
        default: {}
        additionalProperties: false
        properties:
          tau: {description: Time step of the numerical scheme., type: number, exclusiveMinimum: 0, default: 0.25}
          lambda: {description: Data-term weight (smaller is smoother; depends on the range of motion)., type: number, exclusiveMinimum: 0, default: 0.15}
          theta: {description: Coupling of the two variables of the dual scheme., type: number, exclusiveMinimum: 0, default: 0.3}
          scales: {description: Pyramid levels., type: integer, minimum: 1, default: 5}
          warps: {description: Warps per level., type: integer, minimum: 1, default: 5}
          epsilon: {description: Stopping threshold of the inner iterations., type: number, exclusiveMinimum: 0, default: 0.01}
          inner_iterations: {description: Inner iterations per warp., type: integer, minimum: 1, default: 30}
          outer_iterations: {description: Outer iterations per warp., type: integer, minimum: 1, default: 10}
          scale_step: {description: Size ratio of pyramid levels., type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.8}
          gamma: {description: Weight of the illumination-variation term (0 = none)., type: number, minimum: 0, default: 0.0}
          median_filtering: {description: Median filter size applied to the flow (1 = none)., type: integer, minimum: 1, default: 5}
      rlof:
        description: >
          OpenCV's dense RLOF (robust local flow on a grid of points, then
          edge-aware interpolation). Colour input (cross-based support regions
          need RGB).
        type: object
        default: {}
        additionalProperties: false
        properties:
          grid_step: {description: Spacing (px) of the grid of tracked points., type: integer, minimum: 1, default: 6}
          forward_backward_threshold: {description: Drop grid points whose forward-backward error exceeds this (px; 0 = no check)., type: number, minimum: 0, default: 1.0}
          interpolation: {description: "Densification: geo (geodesic), epic (edge-preserving; here it fails at 1004x1004, EPE 2 px) or ric (fails on small images: too few points for its k).", enum: [geo, epic, ric], default: geo}
          small_window: {description: Small support window (px)., type: integer, minimum: 3, default: 9}
          large_window: {description: Large support window (px)., type: integer, minimum: 3, default: 21}
          levels: {description: Pyramid levels., type: integer, minimum: 0, default: 4}
          iterations: {description: Most iterations per level., type: integer, minimum: 1, default: 30}
          post_processing: {description: Fast global smoother on the interpolated flow., type: boolean, default: true}
          variational_refinement: {description: Variational refinement after interpolation., type: boolean, default: false}
  track:
    description: >
      The tracking loop shared by RAWFL, Step A and Step B (paper Fig. 3;
      meshtrack.tracking.loop): per frame pair, texture the model at t, render it,
      flow to frame t+1, scene flow, filter (not RAWFL), deform, until the
      silhouette overlap error is small enough.
    type: object
    default: {}
    additionalProperties: false
    properties:
      tr_ov:
        description: >
          TR_OV: stop iterating a frame pair when the relative silhouette overlap
          error E_ov = sum_k |S_model xor S_video| / sum_k |S_video| is below this.
        type: number
        minimum: 0
        default: 0.02
      max_iterations:
        description: Most deformation iterations per frame pair.
        type: integer
        minimum: 1
        default: 6
      min_improvement:
        description: >
          Stop iterating when an iteration lowers E_ov by less than this fraction
          of its value (the loop "stops improving").
        type: number
        minimum: 0
        default: 0.01
      keep_best:
        description: Keep the iterate with the lowest E_ov (else the last one).
        type: boolean
        default: true
      cached_flow_first_iteration:
        description: >
          In the first iteration of a pair the model is still at its pose of t,
          so its rendering shows what frame t shows: use the flow stage's cached
          frame-to-frame flow there instead of computing the flow of the rendering.
        type: boolean
        default: true
      predict:
        description: >
          Constant-velocity prediction (an addition to the paper): start a pair's
          iterations from X_t + predict * (X_t - X_t-1) when that fits the
          silhouettes of t+1 better than X_t (0 = the paper: start from X_t). The
          flow then only measures the change of velocity, which keeps fast limbs.
        type: number
        minimum: 0
        maximum: 1
        default: 1.0
      predict_variants:
        description: >
          The variants that predict. Step B's Laplacian keeps the velocity field
          smooth, so extrapolating it helps (default walk: 7.4 mm instead of 15.8 mm);
          in Step A and RAWFL every vertex moves on its own and extrapolating a
          vertex's drift doubles it (Step A 43 mm instead of 29 mm).
        type: array
        items: {enum: [rawfl, step_a, step_b]}
        uniqueItems: true
        default: [step_b]
      coarse:
        description: >
          The coarse step before a pair's flow iterations (an addition to the paper;
          docs/METHOD.md 2): while E_ov is above tr_ov, up to `iterations` rigid
          motions of the whole model, each the least-squares fit of its silhouette
          rows in every camera (rim rows reaching max_px, pull rows), kept while E_ov
          falls. A take-off, a landing or a model started off the subject moves by
          more than the flow can bridge; the silhouettes see it at once.
        type: object
        default: {}
        additionalProperties: false
        properties:
          iterations:
            description: Most rigid steps per frame pair (0 = none, the paper).
            type: integer
            minimum: 0
            default: 3
          max_px:
            description: How far (pixels) the rim rows of the coarse step look for the video contour.
            type: number
            exclusiveMinimum: 0
            default: 24.0
          min_px:
            description: >
              Rows asking for less than this (pixels) are left out of the coarse step:
              within the silhouettes' quantisation they say nothing about the pose, and
              a model that fits has none left and does not move (without it, small E_ov
              gains of rigid steps drove a well-tracked ball 55 mm off in 20 frames).
            type: number
            minimum: 0
            default: 2.0
          parts:
            description: >
              The per-part coarse step after the rigid one (docs/METHOD.md 2): the rest
              mesh cut into this many connected patches (tracking.segmentation.segment),
              each fitted rigidly to its own silhouette rows, the field blended by the
              filter's geodesic Gaussian and applied through the variant's deformation,
              kept while E_ov falls; tried from the rigid step's pose and from the start
              pose. Its pose is a second start: the pair's flow iterations run from the
              start without it and from it, and the end whose texture of frame t and
              silhouettes explain frame t+1 better (the residual) is kept: the
              silhouettes alone cannot tell two crossing legs apart. 0 or 1 = none (the
              rigid step only).
            type: integer
            minimum: 0
            default: 12
          part_min_rows:
            description: >
              A part with fewer silhouette rows than this (over its vertices and all
              cameras, rows asking for more than min_px) keeps still in the per-part step.
            type: integer
            minimum: 6
            default: 30
          variants:
            description: The variants that take the coarse step (RAWFL and Step A stay the paper's baselines).
            type: array
            items: {enum: [rawfl, step_a, step_b]}
            uniqueItems: true
            default: [step_b]
      reference:
        description: >
          The reference pass (an addition to the paper; docs/METHOD.md 2): after a
          pair's flow iterations, one more iteration whose flow is taken from the
          model drawn with the texture of frame 0 (not of frame t) to the frame t+1.
          Frame-to-frame flow only says how the surface moved since t, so an error
          along the surface is never seen again and accumulates; the reference
          texture says where each surface point is now. Surface that no camera saw
          at frame 0 gives no flow in it. Costs one flow pass per camera on the
          pairs it runs on.
        type: object
        default: {}
        additionalProperties: false
        properties:
          every:
            description: Run the reference pass on every n-th frame pair (0 = never, the paper).
            type: integer
            minimum: 0
            default: 1
          max_rise:
            description: >
              The pass is kept unless it raises E_ov by more than this fraction of the
              E_ov before it (appearance changes, such as a light, can mislead it).
            type: number
            minimum: 0
            default: 0.1
          gain_sigma_px:
            description: >
              The light on a surface point changes as the subject turns, so the texture
              of frame 0 differs from frame t+1 by a smooth shading field, which biases
              the reference flow. The rendering with the reference texture is first given
              the low frequencies of the rendering with the texture of frame t: the ratio
              of their Gaussian blurs of this sigma (pixels; 3 leaves 0.17 px of the 0.55 px
              bias on the suite's walk). 0 = no correction, the default: on low-contrast
              cloth the blur also carries part of the misplacement the pass is there to
              see (docs/METHOD.md 2).
            type: number
            minimum: 0
            default: 0.0
          variants:
            description: The variants that take the reference pass.
            type: array
            items: {enum: [rawfl, step_a, step_b]}
            uniqueItems: true
            default: [step_b]
      relight:
        description: >
          Shading-aware texture (an addition to the paper; docs/METHOD.md 1d). A texture
          carries the shading of the frame it was taken from; the studio's lights stay
          put while the subject turns, so drawn on the model's new pose it shows the old
          shading and the flow follows the shading part of the way: the tracked surface
          turns too little at every frame pair and the error adds up, and the reference
          pass measures the shading instead of the misplacement. The light (second-order
          spherical harmonics of the normal and an exposure per frame) is estimated from
          the texture of frame 0 against each new frame on the tracked model, and every
          texture is relit from the normals it was taken at to those of the state drawn.
        type: object
        default: {}
        additionalProperties: false
        properties:
          enabled:
            description: Estimate the light and relight the textures (false = the paper).
            type: boolean
            default: true
          variants:
            description: The variants that relight.
            type: array
            items: {enum: [rawfl, step_a, step_b]}
            uniqueItems: true
            default: [rawfl, step_a, step_b]
          sigma_px:
            description: >
              The image and the texture of frame 0 are low-passed by a Gaussian of this
              sigma (pixels) before their ratio is taken, so that the texture's own
              pattern, and a pixel or two of misplacement, cancel.
            type: number
            exclusiveMinimum: 0
            default: 2.0
          ridge:
            description: >
              Weight of the prior "no shading change" per sample: a subject that has not
              turned relative to the light keeps its textures as they are.
            type: number
            minimum: 0
            default: 0.001
          forget:
            description: >
              The factor by which the samples of earlier frames are kept at each new
              frame (1 = a light that never changes; smaller follows a changing light).
            type: number
            exclusiveMinimum: 0
            maximum: 1
            default: 0.95
      aperture:
        description: >
          What the flow can measure (an addition to the paper; docs/METHOD.md 2). On a
          uniform surface (plain clothing) a flow method fills the motion in from the
          surroundings and the noise, and at every frame pair that guess moves a surface
          that may be still; along an edge only the motion across it is measured. Each
          flow vector o is replaced by S (S + tau I)^-1 o, S the structure tensor of the
          flow's source image there: kept where the image is textured, shortened where it
          is not, the rest taken from what the neighbourhood measures (spread_m).
          tau = noise^2 / (4 pi window_px^2 prior_px^2), prior_px being prior_m at the
          depth of the model in that camera.
        type: object
        default: {}
        additionalProperties: false
        properties:
          prior_m:
            description: >
              Standard deviation (metres) of the motion a flow is asked to measure on a
              surface without texture, the zero-mean prior the flow is weighed against
              (0 = no filter, the paper).
            type: number
            minimum: 0
            default: 0.01
          spread_m:
            description: >
              What the flow cannot measure at a pixel it takes from its neighbourhood
              (metres at the model's depth; the sigma of a Gaussian): the flow that best
              explains the measured parts of the flows around it, each in the directions
              it measures (an outline only across itself). 0 = the zero-motion prior
              instead, which stops a moving surface of low contrast.
            type: number
            minimum: 0
            default: 0.05
          noise:
            description: Image noise (grey levels of 0..255) the structure tensor is weighed against.
            type: number
            exclusiveMinimum: 0
            default: 2.0
          window_px:
            description: Sigma (pixels) of the Gaussian window of the structure tensor.
            type: number
            exclusiveMinimum: 0
            default: 3.0
          presmooth_px:
            description: Sigma (pixels) of the blur of the image before its gradients (0 = none).
            type: number
            minimum: 0
            default: 1.0
          variants:
            description: The variants whose flows go through the filter.
            type: array
            items: {enum: [rawfl, step_a, step_b]}
            uniqueItems: true
            default: [step_a, step_b]
      background:
        description: >
          What surrounds the subject in the two flow images. plate: the rendering
          T_k is composited over the camera's clean plate, so its background
          matches frame t+1 (docs/METHOD.md 1a). mask: both images show a uniform grey
          outside their silhouettes (grown by background_margin_px), so the flow's
          regulariser cannot drag the subject's motion towards the static
          background (thin limbs at low resolution). The default since the suite
          showed it (docs/METHOD.md 1a): on 10 suite sequences of 30 frames the ST-AB
          error fell on 9 (run 89 -> 33 mm, skirt 76 -> 38, wave 45 -> 24 mm); it
          needs silhouettes that hold (turn_light, whose light drifts, got worse).
        enum: [plate, mask]
        default: mask
      background_margin_px:
        description: With background mask, pixels of real image kept around each silhouette.
        type: integer
        minimum: 0
        default: 3
      flow_mask_dilation_px:
        description: >
          Flow is computed around the union of the rendered and the video
          silhouette, grown by this many pixels (saves time; no effect inside).
        type: integer
        minimum: 0
        default: 24
      roi:
        description: >
          Region of interest (a meshtrack addition, docs/METHOD.md): per camera and
          iteration, texture, mask and flow only inside the bounding box of the union
          of the rendered and the video silhouette of t+1, grown by
          flow_mask_dilation_px plus the flow's 40 px context margin; the flows are
          those of the whole image (bit-identical), the time spent on pixels the flow
          never sees is saved. false: every array at full image size.
        type: boolean
        default: true
      texture:
        description: Projective texturing (Carranza et al.; docs/METHOD.md 1a).
        type: object
        default: {}
        additionalProperties: false
        properties:
          alpha:
            description: Fall-off exponent of the blending weights (larger favours the best camera).
            type: number
            minimum: 0
            default: 4.0
          band_px:
            description: Width of the band inside the rendered silhouette's rim treated as unseen.
            type: number
            minimum: 0
            default: 2.0
          bake_px:
            description: >
              Baked texture (a meshtrack addition, docs/METHOD.md 1a): > 0 textures a
              lattice of points about this many pixels apart on every drawn triangle once
              per texture and interpolates it for every fragment of every rendering,
              instead of texturing each fragment from the images (the reference pass's
              texture of frame 0 serves the whole sequence). 0 = every fragment exactly.
            type: number
            minimum: 0
            default: 0.0
      sceneflow:
        description: Scene flow from the 2D flows (Vedula et al.; docs/METHOD.md 2).
        type: object
        default: {}
        additionalProperties: false
        properties:
          weights:
            description: >
              Per-camera weights of the least squares: cosine of the viewing angle,
              or the texture's blending weights.
            enum: [cosine, texture]
            default: cosine
          gauss_newton:
            description: Gauss-Newton steps against the finite displacement (0 = linear).
            type: integer
            minimum: 0
            default: 2
          min_condition:
            description: Vertices whose stacked Jacobian has sigma_min/sigma_max below this are invalid.
            type: number
            minimum: 0
            default: 0.01
          min_views:
            description: Cameras a vertex must be seen by to get a scene flow.
            type: integer
            minimum: 2
            default: 2
      filter:
        description: Step A 5 / B V filtering (not RAWFL).
        type: object
        default: {}
        additionalProperties: false
        properties:
          sigma:
            description: Standard deviation of the Gaussian low-pass over the mesh, metres.
            type: number
            exclusiveMinimum: 0
            default: 0.03
          method:
            description: >
              Geodesic neighbourhoods: dijkstra (exact kernel on the mesh graph)
              or diffusion (cheaper for large sigma).
            enum: [dijkstra, diffusion]
            default: dijkstra
          tolerance_px:
            description: Silhouettes are dilated by this many pixels for the validity test.
            type: number
            minimum: 0
            default: 2.0
          camera_tolerance:
            description: >
              A displaced vertex may fall outside this many cameras' silhouettes and
              still be valid (background subtraction loses a thin limb in one view
              now and then; the paper asks for all cameras: 0).
            type: integer
            minimum: 0
            default: 1
          max_step_m:
            description: >
              A measured displacement longer than this (metres per iteration) is
              invalid (0 = no bound, the default and the paper). A bound in metres
              rejects true motion too: in the suite's jump the hands move up to 0.59 m
              between frames, and a bound of 0.25 m left them behind even with the exact
              flow; a single flow outlier is what the filter's robust weights
              (filter.robust) take out.
            type: number
            minimum: 0
            default: 0.0
          fill_invalid:
            description: >
              An invalid displacement (its vertex would leave the silhouettes, or it is
              longer than max_step_m) takes the smoothed displacement of its valid
              neighbourhood instead of zero (false: zero, the paper). Zeroed vertices
              stay behind while the body moves on and end metres away; filled, they
              move with the surface around them.
            type: boolean
            default: true
          robust:
            description: >
              Huber factor of the low-pass's outlier weights (0 = plain normalised
              convolution, the paper): a valid vector whose leave-one-out residual against
              its neighbourhood exceeds this many times the mesh's robust spread of those
              residuals is down-weighted in proportion, so one flow outlier cannot drag its
              vertex or a marker off the surface around it.
            type: number
            minimum: 0
            default: 3.0
          accept_closer:
            description: >
              A vertex that already lies outside the silhouettes may also move by a
              displacement that brings it closer to them (its summed distance outside
              drops by more than half a pixel) though not yet inside (false: only a
              displacement that ends inside is valid, the paper). The test then rejects
              what leaves the subject, not what returns to it.
            type: boolean
            default: true
      silhouette:
        description: >
          Silhouette constraints in the scene flow (an addition to the paper;
          meshtrack.tracking.rim_constraints): rim vertices of the model move towards the
          video silhouette's contour, and vertices outside the video silhouettes are
          pulled back into them. weight 0 and pull 0 turn them off (the paper).
        type: object
        default: {}
        additionalProperties: false
        properties:
          weight:
            description: Weight of a rim row against a flow row (whose weight is the viewing cosine).
            type: number
            minimum: 0
            default: 0.5
          band_px:
            description: Width of the band inside the rendered silhouette's contour whose vertices are rim vertices.
            type: number
            exclusiveMinimum: 0
            default: 1.5
          max_px:
            description: Contours farther than this (pixels) from the model's are ignored (they belong to something else).
            type: number
            exclusiveMinimum: 0
            default: 8.0
          max_cos:
            description: Rim vertices are seen nearly edge-on, |cos| of normal and view direction below this.
            type: number
            exclusiveMinimum: 0
            maximum: 1
            default: 0.5
          pull:
            description: >
              Weight of a pull row against a flow row: a vertex that projects outside
              the video silhouette of t+1 by more than pull_min_px, in more cameras
              than filter.camera_tolerance, moves in each of them along the
              silhouette's distance gradient by the distance it lies outside (visible
              or not: no point of the surface may project outside the subject). The
              rows pull a limb the flow has lost back towards the visual hull however
              far off it is, where the rim rows stop at max_px (0 = no pull).
            type: number
            minimum: 0
            default: 0.5
          pull_min_px:
            description: Pixels outside the video silhouette before a vertex is pulled (quantisation slack).
            type: number
            minimum: 0
            default: 1.0
          cover:
            description: >
              Weight of a coverage row (meshtrack.tracking.rim_constraints.coverage_constraints):
              video contour farther than max_px outside the model's silhouette pulls the
              model's nearest rim vertex towards it (docs/METHOD.md 2; 0 = none, the default).
              Off until it helps more than it costs: on the suite (40 frames, with 1 round of
              step_b.local_rotations) weight 0.5 took jump from 92.6 to 81.0 mm (68.4 with the
              rows in the coarse step too) and walk_fast_tall from 18.9 to 16.8, but walk_quad
              from 12.8 to 14.8 and turn_light from 13.6 to 14.4; the median stayed 12.0.
            type: number
            minimum: 0
            default: 0.0
          carried:
            description: >
              Measure the rim and pull rows of a flow iteration where each camera's own
              flow carries the vertex (its projection plus the flow sampled there), not
              where the vertex is (docs/METHOD.md 2). The video silhouette is that of t+1:
              measured at t, a limb that moves farther than max_px between the frames is
              pulled to the nearest contour of t+1, often the body's, against its flow.
              False: measured at the vertex (the coarse step, which has no flow, always is).
              Suite (40 frames, Step B): jump 113.1 -> 69.7 mm, walk_quad 14.4 -> 13.4,
              walk_fast_tall 6.0 -> 7.3, wave 16.1 -> 16.6 (with filter.max_step_m 0 too:
              jump 38.5, walk_fast_tall 5.6; median 6.5 -> 6.8 mm).
            type: boolean
            default: true
  markers:
    description: >
      Automatic marker selection (paper 3.3): a curvature-based segmentation of the
      aligned scan into patches of similar size, one candidate per patch, kept when
      tsc (eq. 1) and mov (eq. 2) on the Step A motion are below their thresholds.
    type: object
    default: {}
    additionalProperties: false
    properties:
      candidates:
        description: L, the number of patches and so of candidates.
        type: integer
        minimum: 4
        default: 150
      lam:
        description: Weight of curvature in the segmentation's edge costs (0 = plain geodesic Voronoi).
        type: number
        minimum: 0
        default: 3.0
      iterations:
        description: Most Lloyd iterations of the segmentation.
        type: integer
        minimum: 1
        default: 50
      balance_tol:
        description: Target imbalance of the patch sizes (max deviation from the mean, fraction).
        type: number
        exclusiveMinimum: 0
        default: 0.1
      seed:
        description: Seed of the segmentation's first farthest-point seed.
        type: integer
        default: 0
      tr_tsc:
        description: >
          TR_TSC: a candidate is rejected when it projects outside the silhouettes
          in this fraction of (frame, camera) pairs or more.
        type: number
        minimum: 0
        default: 0.05
      tr_mov:
        description: >
          TR_MOV, metres: a candidate is rejected when its displacement departs from
          the mean displacement of all vertices by this much or more on average.
          A limb's motion departs from the body's mean by itself (median mov about
          0.09 m on the synthetic walk), so this only rejects candidates that ran
          away from the body (a flow failure).
        type: number
        minimum: 0
        default: 0.5
      max_step_a_overlap:
        description: >
          tsc and mov are judged on the frames before Step A's silhouette overlap
          error E_ov first exceeds this (null: on all frames, the paper). Step A
          drifts; once its model has left the silhouettes (E_ov 0.5: half the
          silhouette area wrong) it stops moving and every candidate looks bad, so
          those frames say nothing about which vertices it tracked well.
        type: [number, "null"]
        exclusiveMinimum: 0
        default: 0.5
      min_markers:
        description: >
          Fewest markers Step B runs with. When fewer candidates pass tr_tsc and
          tr_mov, too_few says what happens.
        type: integer
        minimum: 1
        default: 20
      too_few:
        description: >
          best: keep the best-scoring rejected candidates (lowest tsc / tr_tsc + mov / tr_mov)
          up to min_markers, log a warning with the thresholds that would have kept them,
          and list them in markers.json (verdict 'marker: best of the rest', shortfall);
          the run goes on. error: stop with that message instead.
        enum: [best, error]
        default: best
      early_overlap_error:
        description: >
          When Step A's E_ov exceeds this in each of its first 3 frames, or the selection
          falls short of min_markers, the stage names the cameras that disagree (the
          model's E_ov per camera, the candidates' misses per camera, leave-one-out
          hulls of frame 0) in the log and markers.json (cameras), before any threshold
          advice. null: only on a shortfall.
        type: [number, "null"]
        exclusiveMinimum: 0
        default: 0.15
  step_b:
    description: The Laplacian deformation of Step B (paper 3.4; meshtrack.tracking.deformation).
    type: object
    default: {}
    additionalProperties: false
    properties:
      marker_weight:
        description: >
          A_ii, the weight of the markers' positional constraints against the
          preservation of the differential coordinates (dimensionless with the
          normalised Laplacian).
        type: number
        exclusiveMinimum: 0
        default: 1.0
      laplacian:
        description: normalized (I - D^-1 W, cotangent; delta in metres) or meyer (-M^-1 C).
        enum: [normalized, meyer]
        default: normalized
      min_neighbours:
        description: Neighbour offsets per marker for its rotation (MST neighbours, augmented).
        type: integer
        minimum: 2
        default: 3
      remove_global_rotation:
        description: Factor out the global rotation of all markers before blending local rotations.
        type: boolean
        default: true
      harmonic_drop_tol:
        description: Harmonic weights below this are dropped (sparse basis; 0 = exact dense basis).
        type: number
        minimum: 0
        default: 0.0001
      dense_weight:
        description: >
          Weight of a soft positional constraint at every vertex, towards its
          position moved by its filtered scene flow (an addition to the paper,
          which constrains the markers only: 0). Lets the well-measured vertices
          between markers drive the mesh too, weakly, while the Laplacian keeps
          the shape; the system stays constant and is factorised once.
        type: number
        minimum: 0
        default: 0.1
      own_unmeasured:
        description: >
          With dense_weight > 0, the soft constraints sit only at the vertices whose own
          scene flow passed the filter; a vertex no camera measures (or whose flow the
          filter rejected) has no target and follows the Laplacian with its rotated
          differential coordinates, instead of being held at its position moved by the
          filter's fill. The system then changes with the measured set and is
          refactorised per iteration (about 0.06 s at 8K triangles, 0.4 s at 27K).
          Off: every vertex has a soft row (one factorisation per sequence). On the
          suite (with own_unmeasured_markers) ST-AB mean error skirt_walk 44.6 -> 12.8 mm,
          kick_4cams 25.1 -> 22.3, run 20.3 -> 19.8, jump 98.3 -> 99.7, walk_circle 10.8 -> 10.9.
        type: boolean
        default: true
      own_unmeasured_markers:
        description: >
          With own_unmeasured, a marker whose scene flow is unmeasured loses its positional
          row too (its target is its filled displacement); a connected component left with
          no row at all keeps its markers'. Its target still enters the marker rotations.
          Without it (own_unmeasured alone) an unmeasured marker's row, a hundred times the
          weight of a soft row, drags the region the Laplacian now owns along the fill:
          skirt_walk 66.9 mm instead of 12.8.
        type: boolean
        default: true
      local_rotations:
        description: >
          Local-global rounds after each Step B solve (an addition to the paper;
          docs/METHOD.md 4e): every vertex's rotation is re-estimated from its 1-ring,
          rest against the solution (as-rigid-as-possible's local step), and the system
          is solved again with the rest differential coordinates rotated by them. The
          marker rotations, blended between markers a limb apart, turn a bent joint's
          differential coordinates too little and the mesh shrinks there. 0 = the paper.
          Suite (40 frames), ST-AB mean error 0 -> 1 round: median 15.3 -> 12.0 mm,
          kick_4cams 17.1 -> 6.8, turn_light 20.8 -> 13.6, walk_circle 12.4 -> 8.4, run
          15.3 -> 12.0, but jump 72.9 -> 92.6 and walk_fast_tall 18.1 -> 18.9; paper-scale
          walk (30 frames) 11.3 -> 11.1 mm, MQLT 0.123 -> 0.066 (template 0.031). 2 rounds
          measured the same as 1 on five sequences (sum of means 56.4 against 56.0 mm).
        type: integer
        minimum: 0
        default: 1
  silhouettes:
    description: >
      The silhouettes stage (results/<seq>/silhouettes/<camera>/<frame>.png): background
      subtraction against the clean plates with Horprasert-style brightness and
      chromaticity distortions (meshtrack/imaging/silhouettes.py), one job per camera.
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
      lighting_compensation:
        description: >
          Per-frame compensation of a global lighting change since the plate was shot (auto
          exposure, white balance, clouds, a light turning): the plate is scaled, per channel,
          to the frame's light, fitted on confidently background pixels. none: off; gain: one
          gain per channel; field: a smooth gain field (for light that changes differently
          across the view, e.g. a wall lit anew while the floor is not).
        enum: [none, gain, field]
        default: field
      compensation_scale:
        description: >
          Size of the gain field's window (Gaussian sigma) as a fraction of the image's larger side.
        type: number
        exclusiveMinimum: 0
        default: 0.05
      match_jpeg:
        description: >
          For a camera whose frames are JPEG files: its plate is encoded like its frames (their
          quantisation tables and chroma subsampling) before subtraction, its thresholds also
          cover the heavy tails of JPEG residuals, and the silhouette's outline is refined
          against the subject's chroma spilling into the background. false: treat JPEG frames
          as lossless.
        type: boolean
        default: true
  hull:
    description: >
      The hull stage (results/<seq>/hull/000000.ply and .json): the visual hull of frame 0 by
      voxel carving, meshed with marching cubes (meshtrack/alignment/hull.py).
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
      (open3d) and a silhouette-overlap refinement (meshtrack/alignment/align.py).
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
      finalists:
        description: >
          The best orientations of the coarse start that get the full ICP and the first
          refinement level; the best refined fit wins (1: the best after ICP against the hull).
        type: integer
        minimum: 1
        maximum: 24
        default: 3
      max_overlap_error:
        description: >
          The aligned scan's overlap error (XOR / silhouette area, all cameras) above which
          the fit is poor: the message names the cameras that disagree most (suite 0.004-0.023,
          tiny 0.049; one camera's frames in JPEG 0.19-0.29, in greyscale 0.73).
        type: number
        exclusiveMinimum: 0
        default: 0.15
      poor_fit:
        description: >
          What a fit above max_overlap_error does: warn logs the one-line message (naming the
          cameras that disagree most) and goes on; error stops the stage with it. warn by
          default: small or low-resolution rigs fit at 0.2 and track well (the tests' tiny
          4-camera 160x120 datasets measure 0.21-0.23), while the suite's 8-camera sequences
          measure 0.004-0.023.
        enum: [error, warn]
        default: warn
      seed:
        description: Seed of the surface sampling.
        type: integer
        default: 0
  capture:
    description: >
      The ingest stage (meshtrack/data/ingest.py, docs/CAPTURE.md): a sequence's capture turned into
      a dataset folder datasets/<seq>/ (docs/DATASET.md) for every sequence with a capture
      entry (which overrides these keys; videos or images, and calibration.file, are needed).
      Nothing is written into the capture's folders. Frames are decoded with OpenCV's FFmpeg,
      rotation metadata applied; frame counts come from decoding, not the container's header.
      The cameras must agree with each other and with the calibration in size and frame rate,
      and every camera needs its frames. Relative paths are relative to the working directory.
      datasets/<seq>/ingest/ holds report.json, report.md (per camera: source, frames, fps,
      rotation, sizes, plate confidence) and plate_confidence/<camera>.png.
    type: object
    default: {}
    additionalProperties: false
    properties:
      videos:
        description: >
          A folder of one video per camera (mp4, mov, avi, mkv, m4v, webm), each named after its
          camera (cam00.mp4, or a name ending in _cam00 / -cam00), or a mapping {camera: file}.
          A video matching no camera of the calibration is an error. Null: give images.
        type: [string, object, "null"]
        additionalProperties: {type: string}
        default: null
      images:
        description: >
          A folder of one image folder per camera (named like videos), or a mapping {camera:
          folder}; png/jpg with any names, in natural order (img2 before img10). Null: give videos.
        type: [string, object, "null"]
        additionalProperties: {type: string}
        default: null
      calibration:
        description: The cameras' calibration, read by meshtrack.data.calibration_formats (docs/CAPTURE.md).
        type: object
        default: {}
        additionalProperties: false
        properties:
          file:
            description: The calibration file or folder (required).
            type: [string, "null"]
            default: null
          format:
            description: auto (from the file's name and content), colmap, toml, easymocap, panoptic, actorshq or nerfstudio.
            enum: [auto, colmap, toml, easymocap, panoptic, actorshq, nerfstudio]
            default: auto
          units:
            description: Unit of the file's translations (m, cm, mm); null is the format's own (the Anipose-style TOML has none and needs it).
            enum: [m, cm, mm, null]
            default: null
          check_units:
            description: Fail when the rig's span is outside 0.2-60 m (a wrong unit), naming the unit that fits.
            type: boolean
            default: true
      cameras:
        description: The cameras to use, a subset of the calibration's; empty is all of them.
        type: array
        items: {type: string}
        default: []
      frames:
        description: >
          The sequence's frames: source frames start, start + step, ... before stop (exclusive).
          stop null: as far as every camera has frames (then their counts after offsets must agree).
        type: object
        default: {}
        additionalProperties: false
        properties:
          start: {description: First source frame (0-based)., type: integer, minimum: 0, default: 0}
          stop: {description: Source frame to stop before; null is the end., type: [integer, "null"], default: null}
          step: {description: Take every step-th frame., type: integer, minimum: 1, default: 1}
      offsets:
        description: >
          Per camera, frames to skip for synchronisation: the sequence's frame k of camera c is
          its source frame start + offsets[c] + k step (may be negative if start allows).
        type: object
        additionalProperties: {type: integer}
        default: {}
      resize:
        description: Scale factor of the frames and plates (0.5 halves them); the calibration is scaled with them.
        type: number
        exclusiveMinimum: 0
        default: 1.0
      fps:
        description: Frame rate for sequence.yaml; null takes the videos' own (25 for image folders).
        type: [number, "null"]
        default: null
      plates:
        description: A folder of clean plates <camera>.png|jpg at the frames' size; null estimates them (plate_estimate).
        type: [string, "null"]
        default: null
      masks:
        description: >
          Masks from another tool instead of plates: a folder of one mask folder per camera (named
          like videos), or a mapping {camera: folder}; one mask per source frame (the same offsets
          and frame selection apply), names in natural order; png/jpg/tif/bmp/webp, 8- or 16-bit or
          float 0-1, grey, colour (any channel) or with alpha (used when it varies). Written to the
          dataset's silhouettes/, which silhouettes.source auto then uses. Without plates, no plate
          is written or estimated. Null: no masks.
        type: [string, object, "null"]
        additionalProperties: {type: string}
        default: null
      mask_threshold:
        description: >
          Subject where a mask exceeds this fraction of its full scale (255, 65535, 1 for float;
          a camera whose first non-empty mask peaks at 1 holds 0/1 masks). Resizing averages first.
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.5
      mask_invert:
        description: The masks mark the background (subject where a mask does not exceed the threshold).
        type: boolean
        default: false
      plate_estimate:
        description: Clean plates estimated from the sequence when plates is null.
        type: object
        default: {}
        additionalProperties: false
        properties:
          method:
            description: >
              mode: per pixel the colour most sampled frames agree on (within tolerance), refined
              to their median; finds the background where it shows in more frames than any one
              colour of the moving subject. median: the per-pixel temporal median; needs the
              background in more than half the frames (on the tiny test ball, silhouettes of
              frame 0 with the estimated plate: IoU 0.84-0.98 with mode, 0.55-0.80 with median).
            enum: [mode, median]
            default: mode
          samples:
            description: Frames sampled evenly over the sequence (memory S x H x W x 3 bytes per camera).
            type: integer
            minimum: 3
            default: 30
          tolerance:
            description: Colour difference (0-255, largest over channels) within which a frame agrees with the plate.
            type: number
            exclusiveMinimum: 0
            default: 12.0
          min_confidence:
            description: >
              A plate pixel is unreliable (reported) when fewer than this fraction of the sampled
              frames agree with it: the subject (almost) never uncovered the background there. On
              the tiny test ball, 0-1.2 % of the pixels at confidence 0.5 are wrong, 5-35 % at 0.4,
              25-70 % at 0.25 (the ball's large checks agree with each other in several frames).
            type: number
            minimum: 0
            maximum: 1
            default: 0.5
          frames:
            description: >
              all: sample the camera's whole take (every source frame, whatever frames selects), so
              a short tracked range still gets a plate from everything the subject uncovered; decodes
              the video once more. sequence: only the sequence's frames (a background that changes
              over the take). On the tiny walk, 6 tracked frames of a 24-frame take: frame 0's
              silhouettes at IoU 0.75-0.92 with all, 0.28-0.65 with sequence.
            enum: [all, sequence]
            default: all
      scan:
        description: >
          The subject's template mesh (PLY, OBJ or GLB; vertex order kept, degenerate faces and
          unreferenced vertices removed with a warning). Null: the visual hull of frame 0
          (silhouettes against the plates, the hull section's settings), remeshed to
          template.faces; coarser than a scan (concavities no camera sees stay filled).
        type: [string, "null"]
        default: null
      scan_units:
        description: Unit of the scan (m, cm, mm), or auto (the unit making its largest extent 0.3-3 m).
        enum: [m, cm, mm, auto]
        default: m
      template:
        description: The template made from the visual hull when there is no scan.
        type: object
        default: {}
        additionalProperties: false
        properties:
          faces:
            description: Target triangle count of the remeshed hull (pymeshlab isotropic remeshing).
            type: integer
            minimum: 200
            default: 5000
      subject:
        description: Free text for sequence.yaml's subject; null names the capture folder.
        type: [string, "null"]
        default: null
  synthetic:
    description: >
      The synthesize stage: synthetic sequences with exact ground truth (the
      paper's Section 4), written to datasets/<seq>/ for every sequence with a
      synthetic entry (which overrides these keys). A human-like template with a
      skeleton (optionally in a skirt with secondary motion) performs a motion
      that starts from its scan pose, seen by a ring of cameras in a textured
      studio, shaded, with a soft shadow and sensor noise. Deterministic: the
      same settings give identical files.
    type: object
    default: {}
    additionalProperties: false
    properties:
      seed:
        description: Seed of every random choice (colours, placement, world and scan transforms, noise).
        type: integer
        default: 0
      motion:
        description: >
          What the subject does: walk (along a circle, or straight across the capture area),
          kick (soccer kicks), turn (on the spot), run (3 m/s, straight across, with a flight
          phase), jump (on the spot, repeated), wave (arms waving overhead), reach (arms
          reaching overhead and to the sides), crouch (squats). Each has its section below.
        enum: [walk, kick, turn, run, jump, wave, reach, crouch]
        default: walk
      clothing:
        description: none (tight clothes) or skirt (a wide skirt that lags and swings, not bound to the legs).
        enum: [none, skirt]
        default: none
      frames:
        description: Number of frames F (frame 0 is the scan pose exactly).
        type: integer
        minimum: 2
        default: 24
      fps:
        description: Frame rate (frames per second).
        type: number
        exclusiveMinimum: 0
        default: 25.0
      subject:
        description: Free text for sequence.yaml's subject; null describes the sequence.
        type: [string, "null"]
        default: null
      template:
        description: The subject's mesh.
        type: object
        default: {}
        additionalProperties: false
        properties:
          faces:
            description: Target triangle count (the result is within a few per cent); the paper's scan has 26K.
            type: integer
            minimum: 500
            default: 8000
          height:
            description: Body height in metres.
            type: number
            minimum: 0.5
            default: 1.68
          arm_angle:
            description: Scan pose (A-pose) arm angle from the vertical, degrees.
            type: number
            minimum: 20
            maximum: 85
            default: 38.0
          weight_blend:
            description: Width (m) over which skinning weights blend across a joint.
            type: number
            exclusiveMinimum: 0
            default: 0.03
          build:
            description: Girth factor (0.8 slim, 1.0 the reference body, 1.35 heavy) of the torso and limbs' horizontal radii; joints, hands, feet and head kept.
            type: number
            minimum: 0.7
            maximum: 1.5
            default: 1.0
          limbs:
            description: Length factor of the upper arms, forearms, thighs and shins (e.g. 0.9-1.1) relative to the torso; the height is kept (the whole body is rescaled to it).
            type: number
            minimum: 0.8
            maximum: 1.2
            default: 1.0
          head:
            description: Head size factor (about the head's base); the height is kept.
            type: number
            minimum: 0.8
            maximum: 1.3
            default: 1.0
          mesh:
            description: Triangulation of the template. isotropic (remeshed, near-equilateral, MQLT ~0.04); quad (quad-dominant artist-like, every quad split along a diagonal, hands and head twice as fine); irregular (varied edge lengths and shapes, see irregularity).
            enum: [isotropic, quad, irregular]
            default: isotropic
          irregularity:
            description: For mesh irregular, how varied the triangles are (0 = isotropic; 1 = strongly graded, jittered); for mesh quad, the fraction (x 0.5) of quads split along their longer diagonal. Raises the template's MQLT.
            type: number
            minimum: 0
            maximum: 1
            default: 0.5
          pieces:
            description: Extra connected pieces meshed apart from the body, each a closed manifold skinned by nearest-body-vertex transfer; hair is a hair cap over the back and top of the head (interpenetrating the head, as artist meshes do). Triangles are shared by area.
            type: array
            items: {enum: [hair]}
            default: []
      skirt:
        description: Shape of the skirt (clothing skirt).
        type: object
        default: {}
        additionalProperties: false
        properties:
          hem_height:
            description: Height of the hem above the floor (m).
            type: number
            default: 0.58
          hem_radius:
            description: Half-width of the hem (m); front-to-back it is 8 % less.
            type: number
            default: 0.30
          folds:
            description: Number of radial folds around the skirt.
            type: integer
            minimum: 0
            default: 9
          fold_amplitude:
            description: Relative depth of the folds at the hem.
            type: number
            minimum: 0
            default: 0.04
      blend:
        description: >
          Seconds over which every motion blends in from the scan pose (a C2 ramp). 0: the
          motion starts abruptly, frame 0 is its pose at t = 0, already at full speed (the
          scan is frame 0 whatever its pose).
        type: number
        minimum: 0
        default: 0.5
      blend_scope:
        description: >
          What blend ramps in. all: the whole motion (pose and root path, from rest with zero
          velocity). arms: only the arm joints (shoulders, elbows, wrists): the body moves at
          full speed from frame 0 (root path, gait, legs, trunk unramped) while the arms lower
          from the scan's A pose within blend seconds (a take that starts in motion).
        enum: [all, arms]
        default: all
      walk:
        description: The walk (motion walk).
        type: object
        default: {}
        additionalProperties: false
        properties:
          speed: {description: Walking speed (m/s)., type: number, minimum: 0, default: 0.7}
          radius:
            description: Radius (m) of the circle walked around the capture centre; 0 walks straight.
            type: number
            minimum: 0
            default: 0.6
          step_length:
            description: >
              Step length (m); null grows it with speed like a real gait: 0.55 m * (speed / 0.7) ** 0.42
              * height / 1.68 (0.78 m at 1.6 m/s), the hip swing with it.
            type: [number, "null"]
            exclusiveMinimum: 0
            default: 0.55
          arm_swing: {description: Arm swing amplitude (degrees)., type: number, default: 22.0}
          arm_angle:
            description: Arm angle from the vertical while walking (degrees); null = 12, or 22 in a skirt.
            type: [number, "null"]
            default: null
          gait:
            description: >
              sine: sinusoidal joint angles (the stance foot slides a few cm). planted: the ankles
              follow footfalls by leg IK, the stance sole on the floor without sliding (heel strike,
              toe-off), as the run does.
            enum: [sine, planted]
            default: sine
          centered:
            description: >
              With radius 0: place the straight walk so the pelvis passes the capture centre at
              mid-sequence (the path is speed x duration long). false: it starts at the centre.
            type: boolean
            default: false
          heading:
            description: >
              Direction of the walk (degrees from the studio x axis, counter-clockwise seen from
              above); null = the seeded random heading.
            type: [number, "null"]
            default: null
      kick:
        description: Soccer kicks, alternating legs (motion kick).
        type: object
        default: {}
        additionalProperties: false
        properties:
          period: {description: Seconds per kick., type: number, exclusiveMinimum: 0, default: 2.2}
          first: {description: The leg that kicks first., enum: [left, right], default: right}
          arm_angle:
            description: Arm angle from the vertical (degrees); null = 30, or 32 in a skirt.
            type: [number, "null"]
            default: null
      turn:
        description: A turn on the spot, stepping (motion turn).
        type: object
        default: {}
        additionalProperties: false
        properties:
          rate: {description: Turning rate (degrees per second)., type: number, default: 90.0}
          direction: {description: Turning direction., enum: [left, right], default: left}
          step_rate: {description: Steps per second while turning., type: number, minimum: 0, default: 1.6}
          arm_angle:
            description: Arm angle from the vertical (degrees); null = 20, or 27 in a skirt.
            type: [number, "null"]
            default: null
      run:
        description: >
          A run along a straight line across the capture area (motion run): the pelvis passes the
          capture centre at mid-sequence; feet planted by leg IK in stance, a flight phase with
          both feet off the floor, forward lean, strong arm swing with bent elbows.
        type: object
        default: {}
        additionalProperties: false
        properties:
          speed: {description: Running speed (m/s)., type: number, exclusiveMinimum: 0, default: 3.0}
          step_length:
            description: Step length (m); null = 1.07 m * (speed / 3) ** 0.6 * height / 1.68.
            type: [number, "null"]
            exclusiveMinimum: 0
            default: null
          duty: {description: Share of the stride each foot is on the floor (below 0.5 there is a flight phase)., type: number, exclusiveMinimum: 0, maximum: 0.9, default: 0.32}
          lift: {description: Height (m) the swing foot rises (the heel kicks up behind)., type: number, minimum: 0, default: 0.3}
          lean: {description: Forward lean of the trunk (degrees)., type: number, default: 10.0}
          arm_swing: {description: Arm swing amplitude at the shoulder (degrees)., type: number, default: 45.0}
          elbow: {description: Mean elbow flexion (degrees)., type: number, default: 90.0}
          arm_angle:
            description: Arm angle from the vertical (degrees); null = 14, or 24 in a skirt.
            type: [number, "null"]
            default: null
          heading:
            description: Direction of the run (degrees from the studio x axis); null = the seeded random heading.
            type: [number, "null"]
            default: null
      jump:
        description: >
          Jumps on the spot (motion jump): crouch, push-off, a ballistic flight with the whole
          body off the floor, landing that absorbs, recovery; arms swing back, then up.
        type: object
        default: {}
        additionalProperties: false
        properties:
          period: {description: "Seconds per jump (at least the jump's phases, about 1.3 s).", type: number, exclusiveMinimum: 0, default: 1.4}
          height: {description: Height (m) the pelvis rises in a ballistic flight (lasting sqrt(8 h / g) seconds)., type: number, exclusiveMinimum: 0, default: 0.25}
          crouch: {description: Depth (m) of the crouch before take-off (80 % of it on landing)., type: number, minimum: 0, default: 0.18}
          tuck: {description: How much higher (m) than the pelvis the feet rise at the apex (knees tucked)., type: number, minimum: 0, default: 0.1}
          arm_swing: {description: "Scale of the arm swing (1 = back 50 degrees, up to 150).", type: number, minimum: 0, default: 1.0}
          arm_angle:
            description: Arm angle from the vertical (degrees); null = 15, or 25 in a skirt.
            type: [number, "null"]
            default: null
      wave:
        description: Arms waving overhead, sideways, the elbow bending (motion wave).
        type: object
        default: {}
        additionalProperties: false
        properties:
          rate: {description: Waves per second (Hz)., type: number, minimum: 0, default: 2.0}
          arms: {description: Which arms wave (the other hangs)., enum: [both, left, right], default: both}
          raise: {description: Mean angle of the waving arm from the vertical (degrees; 180 = straight up)., type: number, default: 135.0}
          amplitude: {description: Sideways amplitude of the wave at the shoulder (degrees)., type: number, default: 25.0}
          elbow: {description: Largest elbow flexion while waving (degrees)., type: number, default: 50.0}
          arm_angle:
            description: Angle from the vertical of an arm that does not wave (degrees); null = 12, or 22 in a skirt.
            type: [number, "null"]
            default: null
      reach:
        description: >
          Reaching (motion reach): both arms overhead, both out to the sides, one up and the other
          out (the trunk bending), forward; a cycle every 1 / rate seconds.
        type: object
        default: {}
        additionalProperties: false
        properties:
          rate: {description: Reaching cycles per second., type: number, minimum: 0, default: 0.45}
          amplitude: {description: Scale of the arm and trunk angles (1 = full reach)., type: number, minimum: 0, default: 1.0}
          arm_angle:
            description: Arm angle from the vertical between reaches (degrees); null = 12, or 22 in a skirt.
            type: [number, "null"]
            default: null
      crouch:
        description: >
          Squats down and up (motion crouch): the feet stay put (leg IK), hips back, trunk
          forward, arms forward for balance; knees to about 100 degrees at the defaults.
        type: object
        default: {}
        additionalProperties: false
        properties:
          rate: {description: Squats per second., type: number, minimum: 0, default: 0.6}
          depth: {description: How far (m) the pelvis drops at the bottom., type: number, minimum: 0, default: 0.32}
          hips_back: {description: How far (m) the pelvis moves back at the bottom., type: number, default: 0.14}
          lean: {description: Forward lean of the trunk at the bottom (degrees)., type: number, default: 35.0}
          arm_angle:
            description: Arm angle from the vertical (degrees); null = 15, or 25 in a skirt.
            type: [number, "null"]
            default: null
      cloth:
        description: >
          The skirt's secondary motion: damped springs around the hem driven by the
          pelvis and the thighs, with air drag, amplitude growing towards the hem.
        type: object
        default: {}
        additionalProperties: false
        properties:
          frequency: {description: Natural frequency of the hem springs (Hz)., type: number, exclusiveMinimum: 0, default: 1.3}
          damping: {description: Damping ratio of the springs., type: number, minimum: 0, default: 0.15}
          drag: {description: "Air drag (1/s): how far the hem trails behind the moving body.", type: number, minimum: 0, default: 5.0}
          leg_drag: {description: Fraction of a thigh's swing that the hem beside it follows., type: number, minimum: 0, default: 0.45}
          flare: {description: "Outward push of the hem when spinning (m per (rad/s)^2).", type: number, minimum: 0, default: 0.03}
          exponent: {description: Amplitude grows as s^exponent from the hips (s = 0) to the hem (s = 1)., type: number, exclusiveMinimum: 0, default: 1.6}
          sectors: {description: Number of spring particles around the hem., type: integer, minimum: 3, default: 12}
          max_offset: {description: Largest offset of a hem particle from its rest place on the hips' frame (m)., type: number, exclusiveMinimum: 0, default: 0.15}
          margin: {description: Clearance kept between skirt and legs (m)., type: number, minimum: 0, default: 0.012}
          substep: {description: Integration time step (s)., type: number, exclusiveMinimum: 0, default: 0.002}
      cameras:
        description: >
          The camera ring (names cam00, cam01, ...): count cameras on a circle
          around the capture centre, looking at it, slightly jittered.
        type: object
        default: {}
        additionalProperties: false
        properties:
          count: {description: Number of cameras K., type: integer, minimum: 2, default: 8}
          resolution:
            description: Image size [width, height] in pixels.
            type: array
            items: {type: integer, minimum: 16}
            minItems: 2
            maxItems: 2
            default: [320, 320]
          focal:
            description: Focal length in pixels; null frames frame_extent metres around the centre in the smaller image side.
            type: [number, "null"]
            default: null
          frame_extent:
            description: With focal null, half the field of view (m) at the ring's centre.
            type: number
            exclusiveMinimum: 0
            default: 1.3
          distance: {description: Radius of the camera circle (m)., type: number, exclusiveMinimum: 0, default: 4.0}
          height: {description: Height of the cameras above the floor (m)., type: number, default: 1.6}
          target_height: {description: Height of the point the cameras look at (m)., type: number, default: 0.9}
          jitter: {description: Random perturbation of camera positions and aim (m)., type: number, minimum: 0, default: 0.03}
          distortion:
            description: Lens distortion model, none (PINHOLE) or opencv (OPENCV with opencv_coeffs).
            enum: [none, opencv]
            default: none
          opencv_coeffs:
            description: OPENCV distortion [k1, k2, p1, p2] (mild by default).
            type: array
            items: {type: number}
            minItems: 4
            maxItems: 4
            default: [-0.06, 0.015, 0.0004, -0.0003]
          heights:
            description: >
              Heights of the cameras above the floor (m) that camera k cycles through
              (heights[k mod n]), e.g. [0.8, 1.6, 2.4]; null = every camera at height.
            type: [array, "null"]
            items: {type: number}
            minItems: 1
            default: null
          spacing:
            description: >
              Irregular spacing round the ring: each camera's angle is moved by up to
              +-spacing/2 of the even spacing 360/count degrees (seeded; 0 = even, below 1
              the order of the cameras is kept and no two coincide).
            type: number
            minimum: 0
            exclusiveMaximum: 1
            default: 0.0
          distance_spread:
            description: >
              Per-camera distance variation: camera k's distance is distance * (1 + u),
              u uniform in +-distance_spread (seeded; 0 = all on the circle). With focal
              null each camera's focal frames frame_extent from its own distance and height.
            type: number
            minimum: 0
            exclusiveMaximum: 1
            default: 0.0
          cutoff:
            description: >
              One camera that sees only part of the subject: {camera: index, zoom: factor}
              multiplies that camera's focal by zoom (e.g. 2: a walking subject leaves
              part of its view); null = none.
            type: [object, "null"]
            required: [camera, zoom]
            properties:
              camera: {description: Index k of the camera (cam<k>)., type: integer, minimum: 0}
              zoom: {description: Factor on its focal length., type: number, exclusiveMinimum: 0}
            additionalProperties: false
            default: null
      texture:
        description: The subject's solid texture (evaluated per ray hit, in rest-pose coordinates).
        type: object
        default: {}
        additionalProperties: false
        properties:
          richness:
            description: >
              0 = every garment one uniform colour (the paper's hard case for
              optical flow) ... 1 = rich texture (stripes, plaid, denim, fine detail).
            type: number
            minimum: 0
            maximum: 1
            default: 0.75
          detail:
            description: >
              Finest texture wavelength (m); null = 2.5 pixel footprints at the
              capture centre (at least 6 mm), so the cameras do not alias the texture.
            type: [number, "null"]
            exclusiveMinimum: 0
            default: null
      lighting:
        description: A directional light (area light for the shadow) plus ambient; Lambert shading.
        type: object
        default: {}
        additionalProperties: false
        properties:
          ambient: {description: Ambient fraction of the light., type: number, minimum: 0, maximum: 1, default: 0.4}
          elevation: {description: Light elevation above the floor (degrees)., type: number, minimum: 0, maximum: 90, default: 55.0}
          azimuth:
            description: Light azimuth in the studio (degrees); null = random from the seed.
            type: [number, "null"]
            default: null
          exposure: {description: Image brightness of a white surface facing the light (x 255)., type: number, exclusiveMinimum: 0, default: 0.95}
          shadow_strength: {description: Darkening of the floor in the subject's shadow (0 = no shadow)., type: number, minimum: 0, maximum: 1, default: 0.35}
          shadow_softness: {description: Angular radius of the light (degrees) that softens the shadow., type: number, minimum: 0, default: 6.0}
          shadow_samples: {description: Light samples per floor point for the shadow., type: integer, minimum: 1, default: 8}
          shadow_cell: {description: Cell size of the floor shadow map (m)., type: number, exclusiveMinimum: 0, default: 0.01}
          change:
            description: >
              A global lighting change over the sequence (a cloud, auto-exposure drift):
              it ramps smoothly (half a cosine) from frame 0 to the last frame. The clean
              plates (background/) keep frame 0's lighting, as a plate shot before the take.
            type: object
            default: {}
            additionalProperties: false
            properties:
              exposure:
                description: The whole image (subject and studio) is scaled from 1 to 1 + exposure (0 = no change).
                type: number
                exclusiveMinimum: -1
                default: 0.0
              azimuth:
                description: The light's azimuth turns by this many degrees (shading and shadow follow; 0 = none).
                type: number
                default: 0.0
      background:
        description: The studio around the capture area (textured floor and wall; the plates show it empty).
        type: object
        default: {}
        additionalProperties: false
        properties:
          wall_radius: {description: Radius of the cylindrical wall (m)., type: number, exclusiveMinimum: 0, default: 6.5}
          wall_height: {description: Height of the wall (m); above it a plain ceiling., type: number, exclusiveMinimum: 0, default: 3.2}
      noise:
        description: Sensor noise.
        type: object
        default: {}
        additionalProperties: false
        properties:
          sigma: {description: Standard deviation of Gaussian noise per channel (8-bit levels)., type: number, minimum: 0, default: 2.0}
      world:
        description: The world frame of the calibration.
        type: object
        default: {}
        additionalProperties: false
        properties:
          random_transform:
            description: Move the studio by a random rigid transform, so no world axis is up and no origin on the floor.
            type: boolean
            default: true
          offset: {description: Largest translation per axis of that transform (m)., type: number, minimum: 0, default: 2.0}
      scan:
        description: The scanner frame of scan.ply (alignment must find scan -> world).
        type: object
        default: {}
        additionalProperties: false
        properties:
          random_transform: {description: Rotate (uniformly at random) and offset the scan., type: boolean, default: true}
          offset: {description: Largest translation per axis (m)., type: number, minimum: 0, default: 1.0}
          scale: {description: Scale of the scan relative to the world (1 = metres)., type: number, exclusiveMinimum: 0, default: 1.0}
          pose_jitter_deg:
            description: >
              The scan's pose differs from frame 0's: every joint turned by a random
              rotation of up to this many degrees (0 = the scan is frame 0's shape exactly).
              Gives the alignment refinement (refine stage) something to correct.
            type: number
            minimum: 0
            default: 0.0
  refine:
    description: >
      The last touch of the initial alignment (paper 3.1; meshtrack.alignment.refine): the
      flow-driven Laplacian scheme deforms the aligned scan at frame 0 until its
      renderings (each camera textured from the others) agree with the frame-0
      images and silhouettes, correcting subtle pose differences between the scan
      and frame 0. The tracking stages start from its result when enabled.
    type: object
    default: {}
    additionalProperties: false
    properties:
      enabled:
        description: Run it (off = tracking starts from the aligned scan).
        type: boolean
        default: true
      method:
        description: The flow method (parameters from the flow section).
        type: string
        default: dis
      iterations:
        description: Most iterations (it stops earlier when E_ov(0) stops improving).
        type: integer
        minimum: 1
        default: 10
      min_improvement:
        description: Stop when an iteration lowers E_ov(0) by less than this fraction.
        type: number
        minimum: 0
        default: 0.0
      candidates:
        description: Markers of the Laplacian scheme (patches of the curvature-based segmentation).
        type: integer
        minimum: 4
        default: 150
      seed:
        description: Seed of the segmentation.
        type: integer
        default: 0
      marker_weight:
        description: Weight of the markers' positional constraints (as step_b.marker_weight).
        type: number
        exclusiveMinimum: 0
        default: 1.0
      dense_weight:
        description: Weight of the soft constraint at every vertex (as step_b.dense_weight).
        type: number
        minimum: 0
        default: 0.1
      filter_sigma:
        description: Gaussian low-pass of the displacements over the mesh, metres.
        type: number
        exclusiveMinimum: 0
        default: 0.03
      silhouette_weight:
        description: Weight of the silhouette rim rows (as track.silhouette.weight; 0 = flow only).
        type: number
        minimum: 0
        default: 0.5
      tolerance_px:
        description: Silhouette dilation of the validity test, pixels.
        type: number
        minimum: 0
        default: 2.0
      camera_tolerance:
        description: Cameras whose silhouette a displaced vertex may miss.
        type: integer
        minimum: 0
        default: 1
      step:
        description: Fraction of the measured correction applied per iteration.
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 1.0
