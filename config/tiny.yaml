# Tiny data for tests: seconds per stage.
sequences:
  tiny:
    synthetic: {motion: walk, clothing: none}
check:
  decode_all: true
