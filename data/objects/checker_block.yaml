# A small checkered block, used as a distractor and occluder.
name: checker_block
shape: box
size: [0.07, 0.07, 0.07]
texture:
  pattern: checker
  size: 256
  seed: 3
  base_color: [0.15, 0.35, 0.8]
  cells: 4
