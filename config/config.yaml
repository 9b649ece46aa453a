# The embedded default: what `make run` tracks. See config/schema.yaml for every
# key, its meaning and its default.
sequences:
  walk:
    synthetic: {motion: walk, clothing: none}
  skirt:
    synthetic: {motion: walk, clothing: skirt}
