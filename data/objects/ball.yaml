# A plain ball, used as a distractor.
name: ball
shape: sphere
size: [0.04]
segments: 48
specular: 0.6
texture:
  pattern: flat
  base_color: [0.2, 0.7, 0.3]
