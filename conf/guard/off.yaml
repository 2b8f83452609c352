# No guard: the model's corrections are commanded as predicted (the paper's protocol).
mode: "off"
margin: 0.1
