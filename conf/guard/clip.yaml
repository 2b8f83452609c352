# Each predicted drive correction is clipped to the training targets' range widened by
# margin x width on both sides; inputs outside the training box + margin are flagged.
mode: clip
margin: 0.1
