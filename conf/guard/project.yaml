# clip, and an input outside the training box + margin is first moved onto the box, so the
# model is never asked to extrapolate.
mode: project
margin: 0.1
