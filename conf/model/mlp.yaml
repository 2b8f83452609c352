# Multilayer perceptron baseline (torch, CPU, deterministic), early stopping on a validation split.
_target_: ppps_bench.models.MLPCompensator
hidden_layers: [64, 64]
activation: tanh
learning_rate: 3.0e-3
weight_decay: 0.0
max_epochs: 2000
batch_size: null
early_stopping: true
validation_fraction: 0.1
patience: 200
random_state: ${seed}
