# A soup-can-sized cylinder with a striped label and lettering.
name: labelled_can
shape: cylinder
size: [0.034, 0.102]
segments: 96
specular: 0.45
texture:
  pattern: stripes
  size: 512
  seed: 5
  base_color: [0.82, 0.12, 0.1]
  cells: 6
  text: SOUP
