# A mustard-bottle-sized bottle with a blob-printed label.
name: bottle
shape: bottle
size: [0.035, 0.19]
segments: 96
specular: 0.35
texture:
  pattern: blobs
  size: 512
  seed: 23
  base_color: [0.95, 0.85, 0.1]
  cells: 7
  text: MUSTARD
