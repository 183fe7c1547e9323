# Gaussian mixture on the first n_pca principal components of the profiles (sets bic_ for k_selection=bic)
_target_: copacc.zoo.clustering.GaussianMixtureClusterer
n_clusters: 3            # replaced by the K selector's choice at fit time
n_pca: 5
covariance_type: full
n_init: 3
reg_covar: 1.0e-06
random_state: ${seed}
