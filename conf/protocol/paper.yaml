_target_: copacc.evaluate.protocol.ProtocolConfig
_convert_: all
train_modes: [manual, override]   # forced-ACC and accepted-ACC events excluded, as in the paper
test_size: 0.2
n_folds: 5
cluster_scope: fold               # fold: leakage-free | all: cluster all events before splitting (the paper, likely)
n_overlays: 4
test_labels: classifier           # hybrid: classifier (the paper) | oracle (true test clusters: the classifier's ceiling)
