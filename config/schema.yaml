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
        description: What the subject does (walk along a circle, soccer kicks, a turn on the spot).
        enum: [walk, kick, turn]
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
        description: Seconds over which every motion blends in from the scan pose (a C2 ramp).
        type: number
        minimum: 0
        default: 0.5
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
          step_length: {description: Step length (m)., type: number, exclusiveMinimum: 0, default: 0.55}
          arm_swing: {description: Arm swing amplitude (degrees)., type: number, default: 22.0}
          arm_angle:
            description: Arm angle from the vertical while walking (degrees); null = 12, or 22 in a skirt.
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
