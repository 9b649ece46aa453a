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
