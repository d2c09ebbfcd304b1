# A hidden semi-Markov model learned online (theta* of Algorithm 1), in compact form.
# Published by operator_node on /hsmm/model (reliable, transient-local, keep-last 1)
# only when the model changed. K states of dimension D; every matrix is row-major,
# the transitions are sparse.

builtin_interfaces/Time stamp

# Identity of the learning history: kept when learning resumes from a saved model,
# new when learning starts from scratch. revision grows with every change.
string model_id
uint64 revision

# Sampling period of the learner, in seconds. Durations below are in steps of dt.
float64 dt

# Names of the D dimensions (joint names), in the order used by means and covariances.
string[] dimension_names

# DP-means distance threshold (lambda) and covariance regulariser (gamma).
float64 distance_threshold
float64 covariance_regularizer

# Per state (length K): state priors pi_i and initial-state probabilities Pi_i.
float64[] priors
float64[] initial

# K*D means, row-major (state by state).
float64[] means

# K*D*(D+1)/2: the lower triangle of each covariance, row by row
# (S00, S10, S11, S20, S21, S22, ...), state by state.
float64[] covariances

# The transition probabilities a_ij, sparse: only the non-zero ones. Entry n says
# a_ij = transition_probabilities[n] for i = transition_from[n], j = transition_to[n].
# The three have the same length (at most K*K); every index is < K; the pairs (i, j)
# are in strictly increasing row-major order (sorted by i, then j; no pair twice);
# every probability is in (0, 1] and the entries of one state i sum to 1. An omitted
# a_ij is 0; no a_ii (durations model the stay); a state with no entry is terminal.
uint32[] transition_from
uint32[] transition_to
float64[] transition_probabilities

# Per state (length K): probability that a stay of the state ends the task (1 for a
# terminal state; > 0 for every state a demonstration ended in). The goals.
float64[] end_probabilities

# Per state (length K): completed runs, mean and variance of the duration in steps.
uint64[] duration_counts
float64[] duration_means
float64[] duration_variances

# Names the operator gave its goals (receptacle "A", "B", ...): empty, or length K
# with "" for an unnamed state; only end states are named. /operator/goal_name and
# /remote/goal_name take them.
string[] goal_names
