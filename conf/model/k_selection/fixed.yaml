# A fixed number of clusters K (no selection)
_target_: copacc.zoo.k_selection.FixedK
k: 3
