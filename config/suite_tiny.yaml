# A tiny version of the benchmark suite (config/suite.yaml) for the tests: two
# sequences off the generator's defaults (a brisk straight walk of a quad-meshed
# template that starts in motion; squats of a template with a separate hair
# piece, seen by cameras at two heights), 4 cameras of 160x160, 6 frames.
#   .venv/bin/python bench/bench_suite.py --configfile config/suite_tiny.yaml --workdir /tmp/suite_tiny
sequences:
  brisk_quad:
    synthetic:
      motion: walk
      seed: 3
      blend: 0.1
      blend_scope: arms
      walk: {speed: 1.3, radius: 0, centered: true, step_length: null, gait: planted}
      template: {mesh: quad}
  crouch_hair:
    synthetic:
      motion: crouch
      seed: 4
      blend: 0.1
      template: {pieces: [hair]}
      cameras: {heights: [1.0, 2.2]}
synthetic:
  frames: 6
  fps: 25
  template: {faces: 3000}
  cameras: {count: 4, resolution: [160, 160]}
