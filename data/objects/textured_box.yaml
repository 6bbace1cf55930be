# A cereal-box-like carton with a printed pattern that differs on every face.
name: textured_box
shape: box
size: [0.16, 0.06, 0.22]
specular: 0.1
texture:
  pattern: blobs
  size: 768
  seed: 11
  base_color: [0.9, 0.78, 0.25]
  cells: 10
  text: POSESERVO
