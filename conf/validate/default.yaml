# Counterfactual validation on the forced-ACC events (copacc.cli.validate; copacc.evaluate.counterfactual)
_target_: copacc.evaluate.counterfactual.ValidationConfig
_convert_: all
rule_features: [speed_deficit, time_headway, rel_speed]   # the potential-override box spans these features ...
rule_quantile: 0.05            # ... from the override events' 5 % to their 95 % quantile
pair_features: [ego_speed, rel_speed, distance, speed_deficit, time_headway, inverse_ttc]   # context matching
pair_max_distance: 0.5         # a matched pair differs by at most this RMS z-score
n_pairs: 3                     # pairs in the figure (the paper shows three)
n_boot: 1000                   # bootstrap resamples of the Wasserstein / KS intervals and the error ratios
level: 0.95
baselines: [mean, ridge, knn, gpr, gmr, mlp]   # end-to-end models (conf/model/<name>.yaml) also checked against the truth
