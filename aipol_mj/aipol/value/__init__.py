"""The value stage: state features and feature maps, U (an ensemble of registered rankers,
the known-region floor), and the model-free Q (random traces, Eq. 9-13); options in `options`."""
