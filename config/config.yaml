# The embedded default: what `make run` tracks. See config/schema.yaml for every
# key, its meaning and its default.
sequences:
  walk:
    synthetic: {motion: walk, clothing: none, seed: 1}
  skirt:
    synthetic: {motion: walk, clothing: skirt, seed: 2}
# Sized so the whole pipeline finishes well within 15 minutes on 2 cores; the
# paper's scale is config/paper.yaml.
synthetic:
  frames: 24
  fps: 25
  template: {faces: 8000}
  cameras: {count: 8, resolution: [320, 320]}
