# Tiny data for tests: seconds per stage.
sequences:
  tiny:
    synthetic: {motion: walk, clothing: none}
synthetic:
  frames: 6
  fps: 10            # few frames, but a few pixels of motion between them
  blend: 0.2
  template: {faces: 3000}
  cameras: {count: 4, resolution: [160, 160]}
check:
  decode_all: true
