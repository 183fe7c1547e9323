# Multinomial logistic regression on the standardised context features (copacc.zoo.classifiers.ScaledLogisticRegression)
_target_: copacc.zoo.classifiers.ScaledLogisticRegression
C: 1.0
max_iter: 1000
class_weight: balanced
