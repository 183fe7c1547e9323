# @package _global_
# Raw-signal classifier: MiniRocket on the pre-manoeuvre context windows instead of the 11 features (does feature engineering matter?).
defaults:
  - override /model/classifier: minirocket
experiment_name: classifier
