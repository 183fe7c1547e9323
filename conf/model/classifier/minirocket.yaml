# Raw-signal classifier: MiniRocket features of the pre-manoeuvre context windows (N, 8, 251) + logistic regression
_target_: copacc.zoo.window_classifiers.WindowRocketClassifier
n_kernels: 10000
variant: minirocket
head: logistic
alpha: 1.0
class_weight: balanced
random_state: ${seed}
n_jobs: 1
