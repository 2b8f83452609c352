# @package model
# Small settings of this model for +experiment=smoke.
hidden_layers: [16, 16]
max_epochs: 60
patience: 20
