# The benchmark suite: sequences that look like real takes, varied along every axis the
# generator has (body, template mesh, motion, start, appearance, lighting, rig), each
# tracked with the default method (RAWFL, ST-A, ST-AB) and evaluated.
#
#   make suite            # or: .venv/bin/python bench/bench_suite.py
#   -> results/suite.md, results/suite.csv, results/suite.png
#
# Rules of the suite: the entries vary ONLY what is synthesized (the synthetic
# section); every tracker parameter is the config's top level, the same for all
# sequences, so a default tuned for one sequence cannot hide here. Sized to run in
# about an hour on 2 cores: 8 cameras of 320x320 unless the rig is the axis, 40
# frames, about 8K triangles (the quad mesh 12K).
sequences:
  # the walk the defaults were tuned on: on a circle, 0.7 m/s, blended in from rest
  walk_circle:
    synthetic: {motion: walk, seed: 101}
  # a brisk straight walk across the volume that starts in motion, the arms lowering
  # from the scan's A pose within 0.3 s (the held-out take's pattern)
  walk_brisk:
    synthetic:
      motion: walk
      seed: 102
      blend: 0.3
      blend_scope: arms
      walk: {speed: 1.3, radius: 0, centered: true, step_length: null, gait: planted}
      cameras: {distance: 5.0, frame_extent: 1.8}
  # fast walk, tall and slim, long limbs, starting abruptly
  walk_fast_tall:
    synthetic:
      motion: walk
      seed: 103
      blend: 0
      walk: {speed: 1.6, radius: 0, centered: true, step_length: null, gait: planted}
      template: {height: 1.92, build: 0.85, limbs: 1.08}
      cameras: {distance: 5.5, frame_extent: 2.0}
  # an artist-like quad-split template (long thin triangles, dense hands and head),
  # plain walk straight across at 1 m/s with the arms lowering from the A pose
  walk_quad:
    synthetic:
      motion: walk
      seed: 104
      blend: 0.32
      blend_scope: arms
      walk: {speed: 1.0, radius: 0, centered: true, step_length: null, gait: planted}
      template: {mesh: quad, faces: 12000, irregularity: 1.0}
      texture: {richness: 0.3}
      cameras: {distance: 5.0, frame_extent: 1.8}
  # a run at 3 m/s (filmed at 50 fps), straight across
  run:
    synthetic:
      motion: run
      seed: 105
      fps: 50
      blend: 0.2
      blend_scope: arms
      cameras: {distance: 5.5, frame_extent: 2.0}
  # repeated jumps, a heavy body with an irregular template mesh
  jump:
    synthetic:
      motion: jump
      seed: 106
      blend: 0
      template: {build: 1.3, mesh: irregular, irregularity: 0.8}
  # fast waving overhead in nearly uniform clothing (the arms go up from the A pose in 0.4 s)
  wave:
    synthetic:
      motion: wave
      seed: 107
      blend: 0.4
      texture: {richness: 0.05}
  # reaching overhead and sideways; a short subject with a big head; cameras at three heights
  reach:
    synthetic:
      motion: reach
      seed: 108
      blend: 0.4
      template: {height: 1.52, head: 1.2}
      cameras: {heights: [0.6, 1.6, 2.5]}
  # squats; the template has a separate hair piece; six irregularly spaced cameras
  crouch:
    synthetic:
      motion: crouch
      seed: 109
      blend: 0.1
      template: {pieces: [hair]}
      cameras: {count: 6, spacing: 0.6}
  # a turn on the spot while the light changes (exposure +8 %, the light turning 20 degrees)
  turn_light:
    synthetic:
      motion: turn
      seed: 110
      blend: 0.1
      texture: {richness: 0.4}
      lighting: {change: {exposure: 0.08, azimuth: 20.0}}
  # a wide skirt, straight walk at 1 m/s starting in motion
  skirt_walk:
    synthetic:
      motion: walk
      clothing: skirt
      seed: 111
      blend: 0.3
      blend_scope: arms
      walk: {speed: 1.0, radius: 0, centered: true, step_length: null, gait: planted}
      cameras: {distance: 5.0, frame_extent: 1.8}
  # soccer kicks seen by only four cameras, irregularly spaced at two heights
  kick_4cams:
    synthetic:
      motion: kick
      seed: 112
      blend: 0.2
      cameras: {count: 4, spacing: 0.5, heights: [1.0, 2.2]}
  # twelve cameras, one zoomed in so the subject leaves part of its view
  walk_12cams_cutoff:
    synthetic:
      motion: walk
      seed: 113
      blend: 0.2
      walk: {speed: 1.0}
      texture: {richness: 0.4}
      cameras: {count: 12, spacing: 0.3, distance_spread: 0.15, cutoff: {camera: 0, zoom: 1.5}}
synthetic:
  frames: 40
  fps: 25
  template: {faces: 8000}
  cameras: {count: 8, resolution: [320, 320]}
