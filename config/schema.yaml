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
        evaluate:
          description: Per-sequence overrides of the evaluate section.
          type: object
        table1:
          description: Per-sequence overrides of the table1 section.
          type: object
        report:
          description: Per-sequence overrides of the report section.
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
          "<method>/<variant>": path of a motion.npz (DESIGN.md format; a relative path is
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
          results/<seq>/<method>/report.
        type: array
        items: {type: string, pattern: "^[A-Za-z0-9_]+$"}
        default: [brox]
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
